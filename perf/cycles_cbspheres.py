"""Render a CS184 Cornell box in Blender's Cycles as the files mean it, for equal-scene comparisons.
(Written for CBspheres_lambertian; CBbunny works too: spheres and the area light are read from the
file, meshes with more than two faces are shaded smooth.)

    blender -b --factory-startup --python perf/cycles_cbspheres.py -- SCENE.dae OUT.pfm SPP SEED
        [--course] [--clamp-indirect C] [--reference REF.pfm] [--sphere SEGMENTS]

Blender 3.4's COLLADA import alone does not give the scene the course renders (checked on
CBspheres_lambertian.dae): the CS184 sphere extension is not imported ("undefined instance_mesh"),
the area light becomes a 1 W point light (the `CGL` `area` extra is ignored), the light quad and
every surface get a Principled BSDF (specular 0.5), the file's normals point into the box and shade
the walls black, and no camera is active; rendered like that, the image is black. This script
imports the file without its normals, makes every material a Lambertian (Diffuse BSDF, roughness
0) of the imported base colour, adds the two r = 0.3 spheres of the file as UV spheres (0.8
Lambertian), removes the point light and the light quad and adds the file's area light as the
only emitter: a 0.6 x 0.8 rectangle at z = 1.49 facing down, one-sided, radiance 10 (an Emission
shader of strength 10, 0 on its back). Cycles: CPU, 2 threads, 480x360, 6 bounces (diffuse 6),
no adaptive sampling, no denoising, Blender's defaults otherwise (Blackman-Harris 1.5 px filter,
progressive multi-jitter, indirect clamp 10). --course puts the camera where this project's
renderer puts it by default (src/scene/camera.cpp: 1.5 box diagonals from the box centre, the
800x600 focal length); without it the file's camera is used as written.

Writes OUT.pfm (linear RGB) and prints the path-tracing time, and with --reference the relMSE
(mean of (x - r)^2 / (r^2 + 0.01), as src/render/error_metrics.cpp) against REF.pfm.
"""
import math
import os
import sys
import time

import xml.etree.ElementTree as ET

import bpy
import mathutils
import numpy as np

NS = {"c": "http://www.collada.org/2005/11/COLLADASchema"}


def cs184_extras(dae):
    """The file's CGL spheres (centre, radius, material) and area lights (matrix, radiance)."""
    root = ET.parse(dae).getroot()
    radius = {}
    for g in root.iterfind(".//c:library_geometries/c:geometry", NS):
        r = g.find("./c:extra/c:technique/c:sphere/c:radius", NS)
        if r is not None:
            radius[g.get("id")] = float(r.text)
    area = {}
    for l in root.iterfind(".//c:library_lights/c:light", NS):
        c = l.find("./c:extra/c:technique/c:area/c:color", NS)
        if c is not None:
            area[l.get("id")] = [float(v) for v in c.text.split()]
    spheres, lights = [], []
    for node in root.iter("{%s}node" % NS["c"]):
        m = node.find("./c:matrix", NS)
        if m is None:
            continue
        mat = mathutils.Matrix([[float(v) for v in m.text.split()][4 * i:4 * i + 4] for i in range(4)])
        g = node.find("./c:instance_geometry", NS)
        if g is not None and g.get("url", "")[1:] in radius:
            im = g.find(".//c:instance_material", NS)
            spheres.append((mat.translation.copy(), radius[g.get("url")[1:]] * mat.col[0].xyz.length,
                            im.get("target")[1:] if im is not None else None))
        li = node.find("./c:instance_light", NS)
        if li is not None and li.get("url", "")[1:] in area:
            lights.append((mat, area[li.get("url")[1:]]))
    xfov = root.find(".//c:library_cameras//c:perspective/c:xfov", NS)
    return spheres, lights, float(xfov.text) if xfov is not None else 49.13434


def read_pfm(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"PF":
            sys.exit(f"{path}: not an RGB PFM")
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        a = np.frombuffer(f.read(w * h * 12), dtype="<f4" if scale < 0 else ">f4").reshape(h, w, 3)
    return a.astype(np.float64)


def write_pfm(path, a):
    h, w, _ = a.shape
    with open(path, "wb") as f:
        f.write(b"PF\n%d %d\n-1.0\n" % (w, h))
        f.write(np.ascontiguousarray(a, dtype="<f4").tobytes())


def lambertian(name, rgb):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (rgb[0], rgb[1], rgb[2], 1.0)
    d.inputs["Roughness"].default_value = 0.0
    nt.links.new(d.outputs["BSDF"], out.inputs["Surface"])
    return m


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    if len(argv) < 4:
        sys.exit(__doc__)
    dae, out_path, spp, seed = argv[0], argv[1], int(argv[2]), int(argv[3])
    opts = argv[4:]
    course = "--course" in opts
    clamp = float(opts[opts.index("--clamp-indirect") + 1]) if "--clamp-indirect" in opts else 10.0
    ref = opts[opts.index("--reference") + 1] if "--reference" in opts else None
    segments = int(opts[opts.index("--sphere") + 1]) if "--sphere" in opts else 256

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.collada_import(filepath=dae, custom_normals=False)
    sc = bpy.context.scene
    sc.camera = bpy.data.objects["Camera"]
    for ob in list(sc.objects):
        if ob.type == "LIGHT" or ob.name == "light":
            bpy.data.objects.remove(ob)
    for ob in sc.objects:
        if ob.type == "MESH":
            for i, m in enumerate(ob.data.materials):
                c = m.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value
                ob.data.materials[i] = lambertian(m.name + "_lambertian", c)
    spheres, lights, xfov = cs184_extras(dae)
    for ob in sc.objects:
        if ob.type == "MESH" and len(ob.data.polygons) > 2:
            ob.data.polygons.foreach_set("use_smooth", [True] * len(ob.data.polygons))
    for centre, r, mat_name in spheres:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments // 2, radius=r, location=centre)
        src = bpy.data.materials.get(mat_name) if mat_name else None
        base = src.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value if src else (0.8, 0.8, 0.8)
        bpy.context.object.data.materials.append(lambertian("sphere_" + str(mat_name), base))
        bpy.ops.object.shade_smooth()
    for mat, rgb in lights:
        # The unit square of the light's node, one-sided, emitting along the node's -Z.
        bpy.ops.mesh.primitive_plane_add(size=1.0)
        light = bpy.context.object
        light.matrix_world = mat @ mathutils.Matrix.Rotation(math.pi, 4, "X")  # plane's +Z normal -> node's -Z
        em = bpy.data.materials.new("emitter")
        em.use_nodes = True
        nt = em.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        e = nt.nodes.new("ShaderNodeEmission")
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        k = max(max(rgb), 1e-30)  # a black light stays black
        e.inputs["Color"].default_value = (rgb[0] / k, rgb[1] / k, rgb[2] / k, 1.0)
        strength = nt.nodes.new("ShaderNodeMath")  # k * (1 - backfacing)
        strength.operation = "MULTIPLY_ADD"
        strength.inputs[1].default_value = -k
        strength.inputs[2].default_value = k
        nt.links.new(geo.outputs["Backfacing"], strength.inputs[0])
        nt.links.new(strength.outputs[0], e.inputs["Strength"])
        nt.links.new(e.outputs["Emission"], out.inputs["Surface"])
        light.data.materials.append(em)
    if course:
        # src/scene/camera.cpp: 1.5 scene diagonals back from the scene's centre along the file's
        # view direction, world up, the 800x600 frame's focal length.
        cam = sc.camera
        corners = [ob.matrix_world @ mathutils.Vector(c) for ob in sc.objects if ob.type == "MESH" for c in ob.bound_box]
        lo = mathutils.Vector([min(c[i] for c in corners) for i in range(3)])
        hi = mathutils.Vector([max(c[i] for c in corners) for i in range(3)])
        target = (lo + hi) / 2
        view = cam.matrix_world.to_quaternion() @ mathutils.Vector((0.0, 0.0, -1.0))
        cam.location = target - view.normalized() * (1.5 * (hi - lo).length)
        cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
        cam.data.sensor_fit = "HORIZONTAL"
        cam.data.angle = 2.0 * math.atan(240.0 / (400.0 / math.tan(math.radians(xfov) / 2.0)))
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.render.threads_mode = "FIXED"
    sc.render.threads = 2
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 480, 360, 100
    sc.cycles.samples = spp
    sc.cycles.max_bounces = 6
    sc.cycles.diffuse_bounces = 6
    sc.cycles.use_adaptive_sampling = False
    sc.cycles.use_denoising = False
    sc.cycles.seed = seed
    sc.cycles.sample_clamp_indirect = clamp
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"

    t0 = time.time()
    bpy.ops.render.render()
    seconds = time.time() - t0
    img = bpy.data.images["Render Result"]
    # The render result's pixels are only readable through a saved file: write EXR, read it back.
    tmp = out_path + ".exr"
    img.save_render(tmp)
    im = bpy.data.images.load(tmp)
    w, h = im.size
    a = np.array(im.pixels[:], dtype=np.float64).reshape(h, w, 4)[:, :, :3]  # bottom row first, as PFM
    write_pfm(out_path, a)
    os.remove(tmp)
    line = f"cycles: {spp} spp in {seconds:.3f} s (render call, scene sync included), mean {a.mean():.5f}"
    if ref:
        r = read_pfm(ref)
        line += f", relMSE {np.mean((a - r) ** 2 / (r * r + 0.01)):.4e} against {ref}"
    print(line)


main()

"""Render a CS184 Cornell box in Blender's Cycles as the files mean it, for equal-scene comparisons.
(Written for CBspheres_lambertian; CBbunny, CBspheres and bunny_unlit under an environment map work
too: spheres, their CGL mirror and glass materials and the area light are read from the file,
meshes with more than two faces are shaded smooth.)

    blender -b --factory-startup --python perf/cycles_cbspheres.py -- SCENE.dae OUT.pfm SPP SEED
        [--course | --look-from X Y Z --look-at X Y Z --vfov DEG] [--filter bh|box] [--bounces N]
        [--clamp-indirect C] [--reference REF.pfm] [--sphere SEGMENTS] [--adaptive] [--env MAP.exr]

Blender 3.4's COLLADA import alone does not give the scene the course renders (checked on
CBspheres_lambertian.dae): the CS184 sphere extension is not imported ("undefined instance_mesh"),
the area light becomes a 1 W point light (the `CGL` `area` extra is ignored), the light quad and
every surface get a Principled BSDF (specular 0.5), the file's normals point into the box and shade
the walls black, and no camera is active; rendered like that, the image is black. This script
imports the file without its normals, makes every material a Lambertian (Diffuse BSDF, roughness 0)
of the imported base colour, adds the two r = 0.3 spheres of the file as UV spheres (0.8
Lambertian), removes the point light, adds the file's area light as the only emitter: a 0.6 x 0.8
rectangle at z = 1.49 facing down, one-sided, radiance 10 (an Emission shader of strength 10, 0 on
its back, added to a Transparent BSDF and casting no shadow: it occludes nothing), unseen by camera
rays, which see the file's light mesh instead (0.8 x 0.6, radiance 10, seen by nothing else), as
this project renders the files. Cycles: CPU, 2 threads, 480x360, 6 bounces (diffuse 6), no adaptive
sampling (--adaptive turns it on with Blender's default threshold and minimum), no denoising,
Blender's defaults otherwise (Blackman-Harris 1.5 px filter, progressive multi-jitter, indirect
clamp 10). --course puts the camera where this project's renderer puts it by
default (src/scene/camera.cpp: 1.5 box diagonals from the box centre, the 800x600 focal length);
--look-from/--look-at/--vfov put it where this project's flags of the same names do (world up,
vertical field of view); without either the file's camera is used as written. --filter box is a 1
px box (this project's default, the course's); --bounces sets Cycles' total and diffuse bounces
(default 6; glossy and transmission bounces too). A sphere of a CGL mirror material is a sharp Glossy
BSDF of its reflectance, of a CGL glass material a sharp Glass BSDF of its index (reflectance and
transmittance equal, which Cycles' glass needs); Cycles' glossy filter is off, its caustics on (the
defaults). --env makes MAP.exr the world's light in this project's orientation (envmaps/README.md:
phi = atan2(-z, x) + pi, theta from +y, in this project's world), by scaling the direction the
Environment Texture node reads by -1 along Blender's x or y as the file's up axis turns it; linear
interpolation (this project's camera rays see it bilinear, its light transport by texel).

Writes OUT.pfm (linear RGB) and prints the time of the render call (Blender's progress lines,
"Time:... | Sample k/N", give its path-tracing phase: perf/cycles_compare.py reads them), and with
--reference the relMSE (mean of (x - r)^2 / (r^2 + 0.01), as src/render/error_metrics.cpp) against
REF.pfm.
"""
import math
import os
import sys
import time

import xml.etree.ElementTree as ET

import bpy
import mathutils
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pfm import read_pfm, relmse, write_pfm  # noqa: E402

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


def cgl_materials(dae):
    """Material id -> ("mirror", reflectance) or ("glass", reflectance, ior) of the CGL extras."""
    root = ET.parse(dae).getroot()
    effects = {}
    vec = lambda e, tag: [float(v) for v in e.findtext(f"c:{tag}", "1 1 1", NS).split()]
    for eff in root.iterfind(".//c:library_effects/c:effect", NS):
        t = eff.find("./c:extra/c:technique[@profile='CGL']", NS)
        if t is None:
            continue
        m, g = t.find("c:mirror", NS), t.find("c:glass", NS)
        if m is not None:
            effects[eff.get("id")] = ("mirror", vec(m, "reflectance"))
        elif g is not None:
            refl, trans = vec(g, "reflectance"), vec(g, "transmittance")
            if refl != trans or float(g.findtext("c:roughness", "0", NS)) != 0:
                sys.exit(f"{dae}: glass {eff.get('id')}: Cycles' sharp Glass BSDF needs reflectance = transmittance, roughness 0")
            effects[eff.get("id")] = ("glass", refl, float(g.findtext("c:ior", "1.5", NS)))
    out = {}
    for mat in root.iterfind(".//c:library_materials/c:material", NS):
        ie = mat.find("c:instance_effect", NS)
        if ie is not None and ie.get("url", "")[1:] in effects:
            out[mat.get("id")] = effects[ie.get("url")[1:]]
    return out


def empty_nodes(block):
    """The node tree of a new material or world, turned on and emptied."""
    block.use_nodes = True
    block.node_tree.nodes.clear()
    return block.node_tree


def bsdf_material(name, node_type, rgb):
    """A material of one BSDF node of colour rgb into the output; returns the material and the node."""
    m = bpy.data.materials.new(name)
    nt = empty_nodes(m)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    b = nt.nodes.new(node_type)
    b.inputs["Color"].default_value = (rgb[0], rgb[1], rgb[2], 1.0)
    nt.links.new(b.outputs["BSDF"], out.inputs["Surface"])
    return m, b


def specular(name, kind):
    """A sharp Glossy (mirror) or Glass BSDF material for a cgl_materials entry."""
    m, b = bsdf_material(name, "ShaderNodeBsdfGlossy" if kind[0] == "mirror" else "ShaderNodeBsdfGlass", kind[1])
    b.distribution = "SHARP"
    if kind[0] == "glass":
        b.inputs["IOR"].default_value = kind[2]
    return m


def environment(sc, path, up):
    """The world: MAP at strength 1 in this project's orientation (see the module's text)."""
    sc.world = bpy.data.worlds.new("env")
    nt = empty_nodes(sc.world)
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    tex = nt.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(path)
    tex.interpolation = "Linear"
    tex.projection = "EQUIRECTANGULAR"
    coord = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.vector_type = "VECTOR"
    # Blender's u = 0.5 - atan2(D.y, D.x) / (2 pi) of the direction D it reads (Cycles'
    # direction_to_equirectangular), ours 0.5 + atan2(-d.z, d.x) / (2 pi) of our d: the direction
    # read is (d.x, d.z, d.y), which is D scaled by (-1, 1, 1) for Z_UP files (d = (-x, z, y)) and
    # by (1, -1, 1) for Y_UP ones (D = (d.x, -d.z, d.y)). Checked on a map of coloured quarters.
    mapping.inputs["Scale"].default_value = (-1.0, 1.0, 1.0) if up == "Z_UP" else (1.0, -1.0, 1.0)
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.0
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])


def lambertian(name, rgb):
    m, d = bsdf_material(name, "ShaderNodeBsdfDiffuse", rgb)
    d.inputs["Roughness"].default_value = 0.0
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
    def vec_opt(name):
        if name not in opts:
            return None
        i = opts.index(name)
        return mathutils.Vector([float(v) for v in opts[i + 1:i + 4]])
    up = ET.parse(dae).getroot().findtext("./c:asset/c:up_axis", "Y_UP", NS).strip()
    # This project's world from the file's (src/scene/dae.cpp): Z_UP (x, y, z) -> (-x, z, y), Y_UP
    # as written; Blender keeps a Z_UP file as written and turns a Y_UP one to (x, -z, y).
    to_blender = {"Z_UP": lambda v: mathutils.Vector((-v.x, v.z, v.y)), "Y_UP": lambda v: mathutils.Vector((v.x, -v.z, v.y))}
    if up not in to_blender and ("--look-from" in opts or "--look-at" in opts):
        sys.exit(f"{dae}: --look-from/--look-at with up axis {up} are not supported")
    look_from, look_at = vec_opt("--look-from"), vec_opt("--look-at")
    if look_from is not None and look_at is not None:
        look_from, look_at = to_blender[up](look_from), to_blender[up](look_at)
    vfov = float(opts[opts.index("--vfov") + 1]) if "--vfov" in opts else None
    pixel_filter = opts[opts.index("--filter") + 1] if "--filter" in opts else "bh"
    bounces = int(opts[opts.index("--bounces") + 1]) if "--bounces" in opts else 6

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.collada_import(filepath=dae, custom_normals=False)
    sc = bpy.context.scene
    sc.camera = bpy.data.objects["Camera"]
    for ob in list(sc.objects):
        if ob.type == "LIGHT":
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
    cgl = cgl_materials(dae)
    for centre, r, mat_name in spheres:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments // 2, radius=r, location=centre)
        src = bpy.data.materials.get(mat_name) if mat_name else None
        base = src.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value if src else (0.8, 0.8, 0.8)
        m = specular("sphere_" + mat_name, cgl[mat_name]) if mat_name in cgl else lambertian("sphere_" + str(mat_name), base)
        bpy.context.object.data.materials.append(m)
        bpy.ops.object.shade_smooth()
    if "--env" in opts:
        environment(sc, opts[opts.index("--env") + 1], up)
    def emitter(rgb, transparent=False):
        em = bpy.data.materials.new("emitter")
        nt = empty_nodes(em)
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
        if transparent:
            # Emission added to a clear surface: the light's rectangle lights the scene and lets
            # every ray through (this project's light-list rectangle occludes nothing).
            add = nt.nodes.new("ShaderNodeAddShader")
            clear = nt.nodes.new("ShaderNodeBsdfTransparent")
            nt.links.new(e.outputs["Emission"], add.inputs[0])
            nt.links.new(clear.outputs["BSDF"], add.inputs[1])
            nt.links.new(add.outputs["Shader"], out.inputs["Surface"])
        else:
            nt.links.new(e.outputs["Emission"], out.inputs["Surface"])
        return em

    for mat, rgb in lights:
        # The unit square of the light's node, one-sided, emitting along the node's -Z: the only
        # emitter of light transport, unseen by camera rays (the scene README's "two traps").
        bpy.ops.mesh.primitive_plane_add(size=1.0)
        light = bpy.context.object
        light.matrix_world = mat @ mathutils.Matrix.Rotation(math.pi, 4, "X")  # plane's +Z normal -> node's -Z
        light.data.materials.append(emitter(rgb, transparent=True))
        light.visible_camera = False
        light.visible_shadow = False
    quad = sc.objects.get("light")
    if quad is not None and quad.type == "MESH":
        # The file's emissive light mesh (0.8 x 0.6, turned 90 degrees from the area light): what
        # camera rays see there, and nothing else does.
        quad.data.materials.clear()
        quad.data.materials.append(emitter(lights[0][1] if lights else (0.0, 0.0, 0.0)))
        for attr in ("visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter", "visible_shadow"):
            setattr(quad, attr, False)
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
    if look_from is not None and look_at is not None:
        cam = sc.camera
        cam.location = look_from
        cam.rotation_euler = (look_at - look_from).to_track_quat("-Z", "Y").to_euler()
        if vfov is not None:
            cam.data.sensor_fit = "VERTICAL"
            cam.data.angle = math.radians(vfov)
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.render.threads_mode = "FIXED"
    sc.render.threads = 2
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 480, 360, 100
    sc.cycles.samples = spp
    sc.cycles.max_bounces = bounces
    sc.cycles.diffuse_bounces = bounces
    sc.cycles.glossy_bounces = bounces
    sc.cycles.transmission_bounces = bounces
    sc.cycles.blur_glossy = 0.0
    if pixel_filter == "box":
        sc.cycles.pixel_filter_type = "BOX"
        sc.cycles.filter_width = 1.0
    sc.cycles.use_adaptive_sampling = "--adaptive" in opts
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
    if sc.cycles.use_adaptive_sampling:
        line += f", adaptive sampling (threshold {sc.cycles.adaptive_threshold:.3g}, minimum {sc.cycles.adaptive_min_samples or 'auto'})"
    if ref:
        r = read_pfm(ref)
        line += f", relMSE {relmse(a, r):.4e} against {ref}"
    print(line)


main()

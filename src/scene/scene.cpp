#include "scene/scene.hpp"

#include "core/file_kind.hpp"

#include "core/error.hpp"

#include <algorithm>
#include <cctype>

namespace pt {

const char* material_kind_name(MaterialKind k) {
  switch (k) {
    case MaterialKind::Diffuse: return "diffuse";
    case MaterialKind::Emission: return "emission";
    case MaterialKind::Mirror: return "mirror";
    case MaterialKind::Glass: return "glass";
    case MaterialKind::Refraction: return "refraction";
    case MaterialKind::Microfacet: return "microfacet";
  }
  return "?";
}

std::string SceneFeatures::describe() const {
  std::string s;
  auto add = [&](bool b, const char* n) {
    if (b) s += (s.empty() ? "" : ", ") + std::string(n);
  };
  add(triangles, "triangles");
  add(spheres, "spheres");
  add(smooth_normals, "smooth normals");
  add(area_lights, "area lights");
  add(point_lights, "point lights");
  add(directional_lights, "directional lights");
  add(ambient_light, "ambient light");
  add(emissive_triangle_lights, "emissive triangles (sampled)");
  add(emissive_geometry, "emissive geometry");
  add(non_diffuse_materials, "non-diffuse materials");
  return s;
}

Bounds3 Scene::bounds() const {
  Bounds3 b;
  for (size_t t = 0; t < tris.size(); ++t) {
    b.grow(tris.vertex(tris.i0[t]));
    b.grow(tris.vertex(tris.i1[t]));
    b.grow(tris.vertex(tris.i2[t]));
  }
  for (size_t i = 0; i < spheres.size(); ++i) {
    b.grow(spheres.center(i) - Vec3(spheres.r[i]));
    b.grow(spheres.center(i) + Vec3(spheres.r[i]));
  }
  return b;
}

void Scene::finalize() {
  const FileLoc where{source, 0, ""};
  if (materials.empty()) {
    Material m;
    m.name = "default (diffuse 0.5)";
    add_material(m);
  }
  const size_t nv = tris.vertex_count();
  if (tris.has_normals() && tris.nx.size() != nv) throw InputError(where, "normal count does not match vertex count");
  for (size_t v = 0; v < nv; ++v)
    if (!all_finite(tris.vertex(uint32_t(v))))
      throw InputError(FileLoc{source, 0, "vertex " + std::to_string(v)}, "NaN or Inf in a vertex position (after transformation)");
  for (size_t t = 0; t < tris.size(); ++t) {
    if (tris.i0[t] >= nv || tris.i1[t] >= nv || tris.i2[t] >= nv)
      throw InputError(FileLoc{source, 0, "triangle " + std::to_string(t)}, "vertex index out of range");
    if (tris.material[t] >= materials.size())
      throw InputError(FileLoc{source, 0, "triangle " + std::to_string(t)}, "material index out of range");
  }
  for (size_t i = 0; i < spheres.size(); ++i)
    if (!all_finite(spheres.center(i)) || !(spheres.r[i] > 0.f) || !std::isfinite(spheres.r[i]))
      throw InputError(FileLoc{source, 0, "sphere " + std::to_string(i)}, "sphere centre/radius must be finite and positive");

  // Emissive triangles of OBJ scenes are real light sources (one light per triangle, sampled by
  // area); the CS184 emissive quads are camera-only (scene README, "two traps").
  lights.erase(std::remove_if(lights.begin(), lights.end(), [](const Light& l) { return l.kind == LightKind::Triangle; }), lights.end());
  for (size_t t = 0; t < tris.size(); ++t) {
    const Material& m = materials[tris.material[t]];
    if (!m.emissive() || m.emission_camera_only) continue;
    Vec3 a, b, c;
    tris.corners(t, a, b, c);
    float area = 0.5f * glm::length(glm::cross(b - a, c - a));
    if (!(area > 0.f)) continue;
    Light L;
    L.kind = LightKind::Triangle;
    L.radiance = m.emission;
    L.triangle = uint32_t(t);
    L.area = area;
    lights.push_back(L);
  }

  const Bounds3 bb = bounds();
  offset_scale = bb.valid() ? pt::offset_scale(bb.lo, bb.hi) : 1.f;

  SceneFeatures f;
  f.triangles = tris.size() > 0;
  f.spheres = spheres.size() > 0;
  f.smooth_normals = tris.has_normals();
  for (auto& l : lights) {
    f.area_lights |= l.kind == LightKind::Area;
    f.point_lights |= l.kind == LightKind::Point;
    f.directional_lights |= l.kind == LightKind::Directional;
    f.ambient_light |= l.kind == LightKind::Ambient;
    f.emissive_triangle_lights |= l.kind == LightKind::Triangle;
  }
  for (auto& m : materials) {
    f.emissive_geometry |= m.emissive();
    f.non_diffuse_materials |= m.kind != MaterialKind::Diffuse && m.kind != MaterialKind::Emission;
  }
  features = f;
}

Scene load_scene(const std::string& path) {
  auto ends_with = [&](const char* ext) {
    std::string e(ext);
    if (path.size() < e.size()) return false;
    std::string tail = path.substr(path.size() - e.size());
    for (auto& ch : tail) ch = char(std::tolower(ch));
    return tail == e;
  };
  if (ends_with(".dae")) {
    require_kind(path, read_head(path), "XML", "COLLADA (an XML file)");
    return load_dae(path);
  }
  if (ends_with(".obj")) {
    const std::string head = read_head(path);
    const std::string kind = file_kind(head);
    if (kind != "text") require_kind(path, head, "OBJ text", "OBJ text");
    return load_obj(path);
  }
  throw InputError(FileLoc{path, 0, ""}, "unknown scene format (expected .dae or .obj)");
}

}  // namespace pt

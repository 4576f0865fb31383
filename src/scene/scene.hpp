#pragma once
// The scene in structure-of-arrays form (DESIGN.md, data flow 1).
#include "core/math.hpp"

#include <string>
#include <vector>

namespace pt {

enum class MaterialKind { Diffuse, Emission, Mirror, Glass, Refraction, Microfacet };
const char* material_kind_name(MaterialKind k);

struct Material {
  std::string name;
  MaterialKind kind = MaterialKind::Diffuse;
  Vec3 albedo{0.5f};        ///< diffuse reflectance
  Vec3 emission{0.f};       ///< radiance leaving the surface (Emission, or OBJ Ke)
  Vec3 reflectance{0.f};    ///< mirror / glass
  Vec3 transmittance{0.f};  ///< glass / refraction
  float ior = 1.f;          ///< glass / refraction (smooth dielectrics)
  float alpha = 0.f;        ///< microfacet roughness
  Vec3 eta{0.f}, k{0.f};    ///< microfacet conductor
  /// CS184 rule (scene README, "two traps"): an emissive mesh that duplicates the light-list
  /// rectangle is seen by camera rays only; OBJ Ke meshes are real emitters (false).
  bool emission_camera_only = false;
  /// OBJ Ke: emits from both sides (OBJ/MTL says nothing of sides; Blender and Cycles emit from
  /// both); COLLADA emitters emit from their front (false). --one-sided-emitters clears it.
  bool emission_two_sided = false;
  bool emissive() const { return emission.x > 0.f || emission.y > 0.f || emission.z > 0.f; }
};

enum class LightKind { Area, Point, Directional, Ambient, Triangle };

struct Light {
  LightKind kind = LightKind::Point;
  Vec3 radiance{0.f};             ///< area/ambient/directional radiance, point intensity
  Vec3 position{0.f};             ///< area: centre; point: position
  Vec3 direction{0.f};            ///< area: emitting normal; directional: toward the light (unit)
  Vec3 edge_u{0.f}, edge_v{0.f};  ///< area: full edges; the rectangle spans centre +- edge/2
  float area = 0.f;
  uint32_t triangle = 0;  ///< Triangle: the emissive triangle's index
  /// Point: intensity / (constant + linear d + quadratic d^2) at distance d (COLLADA 1.4.1's
  /// light/point attenuation); inverse-square (0, 0, 1) when the file gives none.
  Vec3 attenuation{0.f, 0.f, 1.f};
  bool attenuation_given = false;  ///< the file stated the attenuation (--point-falloff file keeps it)
};

/// The triangle mesh, indexed, SoA.
struct TriangleSoA {
  std::vector<float> px, py, pz;     ///< vertex positions
  std::vector<float> nx, ny, nz;     ///< per-vertex shading normals (empty: flat shading)
  std::vector<uint32_t> i0, i1, i2;  ///< vertex indices per triangle
  std::vector<uint32_t> material;    ///< per-triangle material id
  size_t size() const { return i0.size(); }
  size_t vertex_count() const { return px.size(); }
  bool has_normals() const { return !nx.empty(); }
  Vec3 vertex(uint32_t v) const { return {px[v], py[v], pz[v]}; }
  Vec3 normal(uint32_t v) const { return {nx[v], ny[v], nz[v]}; }
  void corners(size_t t, Vec3& a, Vec3& b, Vec3& c) const {
    a = vertex(i0[t]);
    b = vertex(i1[t]);
    c = vertex(i2[t]);
  }
  uint32_t add_vertex(const Vec3& p) {
    px.push_back(p.x);
    py.push_back(p.y);
    pz.push_back(p.z);
    return uint32_t(px.size() - 1);
  }
  void add_triangle(uint32_t a, uint32_t b, uint32_t c, uint32_t m) {
    i0.push_back(a);
    i1.push_back(b);
    i2.push_back(c);
    material.push_back(m);
  }
};

struct SphereSoA {
  std::vector<float> cx, cy, cz, r;
  std::vector<uint32_t> material;
  size_t size() const { return r.size(); }
  Vec3 center(size_t i) const { return {cx[i], cy[i], cz[i]}; }
  void add(const Vec3& c, float radius, uint32_t m) {
    cx.push_back(c.x);
    cy.push_back(c.y);
    cz.push_back(c.z);
    r.push_back(radius);
    material.push_back(m);
  }
};

/// The camera as the file describes it, before any framing rule is applied.
struct CameraDesc {
  bool present = false;
  Vec3 position{0.f, 0.f, 0.f};
  Vec3 view_dir{0.f, 0.f, -1.f};   ///< unit
  Vec3 up{0.f, 1.f, 0.f};          ///< unit
  float hfov = 50.f, vfov = 35.f;  ///< degrees, as written
  float znear = 0.01f, zfar = 1e6f;
};

/// What the scene contains; the renderer picks stage kernels from it (DESIGN.md).
struct SceneFeatures {
  bool triangles = false, spheres = false;
  bool area_lights = false, point_lights = false, directional_lights = false, ambient_light = false;
  bool emissive_geometry = false, emissive_triangle_lights = false;
  bool smooth_normals = false;
  bool non_diffuse_materials = false;
  bool can_light_sample() const { return area_lights || point_lights || directional_lights || ambient_light || emissive_triangle_lights; }
  std::string describe() const;
};

struct Bounds3 {
  Vec3 lo{kInf}, hi{-kInf};
  void grow(const Vec3& p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  void grow(const Bounds3& b) {
    lo = glm::min(lo, b.lo);
    hi = glm::max(hi, b.hi);
  }
  bool valid() const { return lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z; }
  Vec3 center() const { return 0.5f * (lo + hi); }
  Vec3 extent() const { return hi - lo; }
  float half_area() const {
    Vec3 e = glm::max(hi - lo, Vec3(0.f));
    return e.x * e.y + e.y * e.z + e.z * e.x;
  }
};

struct Scene {
  std::string source;  ///< file it came from
  TriangleSoA tris;
  SphereSoA spheres;
  std::vector<Material> materials;
  std::vector<Light> lights;
  CameraDesc camera;
  bool is_cs184 = false;  ///< loaded from COLLADA: course framing and emitter rule apply
  SceneFeatures features;
  float offset_scale = 1.f;  ///< coordinate magnitude for offset_ray_origin (set by finalize)

  uint32_t add_material(const Material& m) {
    materials.push_back(m);
    return uint32_t(materials.size() - 1);
  }
  size_t primitive_count() const { return tris.size() + spheres.size(); }
  Bounds3 bounds() const;
  /// Checks indices and finiteness, computes features, adds OBJ emitters as triangle lights.
  void finalize();
};

/// Load by extension (.dae / .obj). Throws InputError naming the file and place.
Scene load_scene(const std::string& path);
Scene load_dae(const std::string& path);
Scene load_obj(const std::string& path);
/// Parse from memory (the fuzz targets and tests use these); `name` is used in messages.
Scene load_dae_from_memory(const std::string& text, const std::string& name);
Scene load_obj_from_memory(const std::string& text, const std::string& name, const std::string& mtl_dir = "");

}  // namespace pt

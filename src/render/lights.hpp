#pragma once
// Light sampling for next-event estimation. Area rectangles (CS184 light list), point lights with
// 1/r^2 falloff, directional lights, the ambient +Y hemisphere, and emissive triangles of OBJ
// scenes grouped into one mesh light sampled by power.
#include "core/math.hpp"
#include "scene/scene.hpp"

#include <vector>

namespace pt {

/// One next-event sample: direction, distance to the light point (kInf for directional/ambient),
/// and `value` such that the estimate is f * |cos_s| * value (value = Li / pdf in solid angle).
struct LightSample {
  Vec3 wi{0.f};
  float dist = 0.f;
  Vec3 target{0.f};  ///< point on the light, already offset off the emitter (finite lights)
  Vec3 value{0.f};
  float pdf = 0.f;     ///< solid-angle pdf of this sample (0 for delta lights)
  bool valid = false;
  bool delta = false;  ///< point/directional: one sample is exact
};

struct LightUnit {
  int light = -1;       ///< index into scene.lights, or -1 for the mesh-light group
  int samples = 1;
};

struct LightSet {
  std::vector<Light> lights;           ///< non-triangle lights
  std::vector<uint32_t> mesh_tris;     ///< emissive triangles (OBJ Ke)
  std::vector<float> mesh_cdf;         ///< running power, normalized to 1 at the end
  std::vector<Vec3> mesh_radiance;
  float mesh_power = 0.f;
  std::vector<LightUnit> units;        ///< what one shading point samples
  std::vector<int> area_rects;         ///< indices of area lights (for probe/specular hits)
  std::vector<int32_t> tri_light;      ///< triangle -> index into mesh_tris, or -1
  int area_samples = 1, mesh_samples = 1, ambient_samples = 1;  ///< NEE samples per light (-l)
  bool has_ambient = false;
  Vec3 ambient{0.f};
  float offset_scale = 1.f;            ///< scene magnitude for offset_ray_origin

  static LightSet build(const Scene& scene, int light_samples);
  /// Sample light unit u from point p (ng: geometric normal toward the side being lit).
  LightSample sample(const Scene& scene, const LightUnit& u, const Vec3& p, float u1, float u2, float u3) const;
  /// Closest front-facing hit of an area rectangle in (0, tmax): radiance, distance and, for MIS,
  /// the solid-angle pdf with which next-event estimation would have sampled that point.
  bool hit_area_light(const Ray& r, float tmax, float& t, Vec3& L, float* pdf = nullptr) const;
  /// Solid-angle pdf of next-event sampling of emissive triangle `tri` at a point seen at distance
  /// t with cosine cos_l (0 if the triangle is no light).
  float mesh_light_pdf(uint32_t tri, float area, float t, float cos_l) const;
  /// Solid-angle pdf of ambient sampling for direction d.
  float ambient_pdf(const Vec3& d) const { return d.y > 0.f ? d.y * kInvPi : 0.f; }
  size_t unit_count() const { return units.size(); }
};

}  // namespace pt

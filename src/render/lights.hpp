#pragma once
// Light sampling for next-event estimation. Area rectangles (CS184 light list), point lights with
// 1/r^2 falloff, directional lights, the ambient +Y hemisphere, and emissive triangles of OBJ
// scenes grouped into one mesh light sampled by power.
#include "core/macros.hpp"
#include "core/math.hpp"
#include "render/environment.hpp"
#include "render/guided_cdf.hpp"
#include "render/sampling.hpp"
#include "scene/scene.hpp"

#include <algorithm>

#include <vector>

namespace pt {

/// --point-falloff: a point light's intensity over the file's attenuation (COLLADA's constant +
/// linear d + quadratic d^2; 1/d^2 where the file gives none), over d^2 whatever the file says, or
/// not at all (the course's reference renderer).
enum class PointFalloff { File, InverseSquare, None };

/// One next-event sample: direction, distance to the light point (kInf for directional/ambient),
/// and `value` such that the estimate is f * |cos_s| * value (value = Li / pdf in solid angle).
struct LightSample {
  Vec3 wi{0.f};
  float dist = 0.f;
  Vec3 target{0.f};  ///< point on the light, already offset off the emitter (finite lights)
  Vec3 value{0.f};
  float pdf = 0.f;  ///< solid-angle pdf of this sample (0 for delta lights)
  bool valid = false;
  bool delta = false;  ///< point/directional: one sample is exact
};

/// Solid-angle pdf of the ambient light's samples for direction d (unit) at a receiver of normal
/// n. Sky (receiver false): cosine-weighted around +Y, cos_y / pi. Receiver: cosine-weighted
/// around n and folded into the sky (a direction below y = 0 mirrored above it), so its density
/// at d is the cosine lobe's at d and at d's mirror image: (max(0, d.n) + max(0, d'.n)) / pi.
PT_FORCEINLINE float ambient_light_pdf(bool receiver, const Vec3& d, const Vec3& n) {
  const float c = glm::dot(d, n), cm = d.x * n.x - d.y * n.y + d.z * n.z;
  const float folded = ((c > 0.f ? c : 0.f) + (cm > 0.f ? cm : 0.f)) * kInvPi;
  return d.y > 0.f ? (receiver ? folded : d.y * kInvPi) : 0.f;
}

/// What one shading point samples `samples` times: a light of the list, the emissive triangles
/// as one mesh light (by power), or the environment map.
struct LightUnit {
  enum class Kind { list, mesh, environment };
  Kind kind = Kind::list;
  uint32_t light = 0;  ///< Kind::list: the index into LightSet::lights
  int samples = 1;
};

struct LightSet {
  std::vector<Light> lights;        ///< non-triangle lights
  std::vector<uint32_t> mesh_tris;  ///< emissive triangles (OBJ Ke)
  GuidedCdf mesh_pick;              ///< over mesh_tris, by power
  std::vector<Vec3> mesh_radiance;
  std::vector<uint8_t> mesh_two_sided;  ///< per mesh triangle: emits from both sides
  float mesh_power = 0.f;
  std::vector<LightUnit> units;       ///< what one shading point samples
  std::vector<int> area_rects;        ///< indices of area lights (for probe/specular hits)
  std::vector<int32_t> tri_light;     ///< triangle -> index into mesh_tris, or -1
  int samples_per_light = 1;          ///< -l: next-event samples per area, mesh and ambient light
  bool product_area_sampling = true;  ///< area lights: bilinear product density (false: uniform in area)
  bool ambient_receiver = true;       ///< the ambient light: around the receiver's normal (false: around +Y)
  bool has_ambient = false;
  Vec3 ambient{0.f};
  const EnvironmentMap* env = nullptr;  ///< -e: sampled as one unit of samples_per_light samples

  /// falloff: how point lights fall off (PointFalloff: the file's attenuation, 1/d^2, or none);
  /// env: the environment map, or null.
  /// one_sided_emitters: OBJ Ke triangles emit from their front only.
  static LightSet build(const Scene& scene, int light_samples, PointFalloff falloff = PointFalloff::File,
                        const EnvironmentMap* env = nullptr, bool one_sided_emitters = false);
  /// Sample light unit u from point p with shading normal n on the lit side (area lights fit
  /// their density to it; the other kinds ignore it).
  LightSample sample(const Scene& scene, const LightUnit& u, const Vec3& p, const Vec3& n, float u1, float u2, float u3) const;
  /// The mesh light's sample of its triangle k (mesh_pick drew it by u3) from point p; branch-free
  /// but for the two-sided flag.
  LightSample mesh_sample(const Scene& scene, size_t k, const Vec3& p, float u1, float u2) const;
  /// Closest front-facing hit of an area rectangle in (0, tmax): radiance, distance and, for MIS,
  /// the solid-angle pdf with which next-event estimation would have sampled that point from the
  /// ray's origin with shading normal n.
  bool hit_area_light(const Ray& r, float tmax, float& t, Vec3& L, float* pdf = nullptr, const Vec3& n = Vec3(0.f)) const;
  /// Solid-angle pdf of next-event sampling of emissive triangle `tri` at a point seen at distance
  /// t with cosine cos_l to its geometric normal (0 if the triangle is no light, or one-sided and
  /// seen from behind).
  float mesh_light_pdf(uint32_t tri, float area, float t, float cos_l) const;
  /// Solid-angle pdf of ambient sampling for direction d from a receiver of normal n.
  float ambient_pdf(const Vec3& d, const Vec3& n) const { return ambient_light_pdf(ambient_receiver, d, n); }
  size_t unit_count() const { return units.size(); }
};

/// Next-event sample of point q (normal nl, one-sided) of an emitter of radiance `radiance`, drawn
/// with area density pdf_area, seen from p. Branch-free (the shade stage's batches vectorize it);
/// the fields of an invalid sample are unspecified.
inline LightSample finite_light_sample(const Vec3& p, const Vec3& q, const Vec3& nl, const Vec3& radiance, float pdf_area,
                                       float offset_scale) {
  LightSample s;
  const Vec3 d = q - p;
  const float d2 = glm::dot(d, d);
  const float dist = std::sqrt(d2);
  s.wi = d / dist;
  const float cos_l = -glm::dot(s.wi, nl);
  s.target = offset_ray_origin(q, nl, offset_scale);
  s.dist = glm::length(s.target - p);
  // Area pdf to solid angle: pdf_w = pdf_A * d^2 / cos_l.
  s.value = radiance * (cos_l / (pdf_area * d2));
  s.pdf = pdf_area * d2 / cos_l;
  // cos_l > 0: emitters are one-sided.
  s.valid = (d2 > 0.f) & (cos_l > 0.f) & std::isfinite(s.value.x) & std::isfinite(s.value.y) & std::isfinite(s.value.z);
  return s;
}

/// Floor of the corner weights (area_light_weights), as a fraction of the largest.
inline constexpr float kAreaWeightFloor = 0.01f;

/// Corner weights of area light L's bilinear sampling density seen from p with normal n: the
/// unoccluded integrand's geometric factor cos_s * cos_l / d^2 at the corners (0,0) = centre -
/// (edge_u + edge_v) / 2, (1,0), (0,1), (1,1), each at least kAreaWeightFloor of the largest so that
/// the density is positive wherever the integrand can be; all 1 (uniform) when none is positive
/// and finite. Product sampling by a bilinear warp of the light's parameter square (Hart et al.
/// 2020, "Practical Product Sampling by Fitting and Composing Warps", EGSR; here on the area
/// parametrization). Branch-free and forced inline, the corners written out rather than looped over
/// and the maxima as selects (std::fmax is a libm call without -ffast-math): any of those stopped
/// the shade stage's batches from vectorizing.
PT_FORCEINLINE void area_light_weights(const Light& L, const Vec3& p, const Vec3& n, float w[4]) {
  const Vec3 c00 = L.position - 0.5f * (L.edge_u + L.edge_v) - p;
  auto weight = [&](const Vec3& d) {
    const float inv = 1.f / std::sqrt(glm::dot(d, d));
    const float cs = glm::dot(n, d) * inv, cl = -glm::dot(L.direction, d) * inv;
    const float g = cs * cl * (inv * inv);
    return (cs > 0.f) & (cl > 0.f) ? g : 0.f;
  };
  const float g0 = weight(c00), g1 = weight(c00 + L.edge_u), g2 = weight(c00 + L.edge_v), g3 = weight(c00 + L.edge_u + L.edge_v);
  const float m01 = g0 > g1 ? g0 : g1, m23 = g2 > g3 ? g2 : g3, gmax = m01 > m23 ? m01 : m23;
  const bool usable = (gmax > 0.f) & (gmax < kInf);
  const float floor = kAreaWeightFloor * gmax;
  w[0] = usable ? (g0 > floor ? g0 : floor) : 1.f;
  w[1] = usable ? (g1 > floor ? g1 : floor) : 1.f;
  w[2] = usable ? (g2 > floor ? g2 : floor) : 1.f;
  w[3] = usable ? (g3 > floor ? g3 : floor) : 1.f;
}

/// The point of area light L at (x, y) on its parameter square, drawn with density `density` over
/// the square, seen from p.
PT_FORCEINLINE LightSample area_light_point(const Light& L, const Vec3& p, float x, float y, float density, float offset_scale) {
  const Vec3 q = L.position + (x - 0.5f) * L.edge_u + (y - 0.5f) * L.edge_v;
  return finite_light_sample(p, q, L.direction, L.radiance, density / L.area, offset_scale);
}

/// Product sampling's step after the weights (area_light_weights(L, p, n, w)), which all of a
/// point's samples of one light share: the shade stage's batches compute them once per point.
PT_FORCEINLINE LightSample area_light_sample_weighted(const Light& L, const Vec3& p, const float w[4], float u1, float u2,
                                                      float offset_scale) {
  float x, y;
  sample_bilinear(u1, u2, w, x, y);
  return area_light_point(L, p, x, y, bilinear_pdf(x, y, w), offset_scale);
}

/// Sample (u1, u2) of area light L seen from p (shading normal n): uniform in area, or (product)
/// by the bilinear density of area_light_weights.
PT_FORCEINLINE LightSample area_light_sample(const Light& L, const Vec3& p, const Vec3& n, float u1, float u2, float offset_scale,
                                             bool product) {
  if (!product) return area_light_point(L, p, u1, u2, 1.f, offset_scale);
  float w[4];
  area_light_weights(L, p, n, w);
  return area_light_sample_weighted(L, p, w, u1, u2, offset_scale);
}

/// Point light L (intensity L.radiance over L.attenuation's constant + linear d + quadratic d^2)
/// seen from p; branch-free.
/// (The light's vectors are read component by component in these three: a copy of the whole Vec3
/// from the Light keeps the shade stage's loops of them scalar.)
inline LightSample point_light_sample(const Light& L, const Vec3& p) {
  LightSample s;
  const Vec3 q(L.position.x, L.position.y, L.position.z);
  const Vec3 d = q - p;
  const float d2 = glm::dot(d, d);
  s.dist = std::sqrt(d2);
  s.wi = d / s.dist;
  s.target = q;
  s.value = L.radiance / (L.attenuation.x + L.attenuation.y * s.dist + L.attenuation.z * d2);
  s.valid = d2 > 0.f;
  s.delta = true;
  return s;
}

/// Directional light L (toward L.direction, radiance L.radiance).
inline LightSample directional_light_sample(const Light& L) {
  LightSample s;
  s.wi = Vec3(L.direction.x, L.direction.y, L.direction.z);
  s.dist = kInf;
  s.value = Vec3(L.radiance.x, L.radiance.y, L.radiance.z);
  s.valid = s.delta = true;
  return s;
}

/// Ambient light L over the +Y hemisphere, by ambient_light_pdf's density for a receiver of
/// normal n; branch-free.
inline LightSample ambient_light_sample(const Light& L, bool receiver, const Vec3& n, float u1, float u2) {
  LightSample s;
  const Vec3 l = sample_cosine_hemisphere(u1, u2);
  const Vec3 around_n = to_world(l, n);
  s.wi = select3(receiver, Vec3(around_n.x, std::fabs(around_n.y), around_n.z), Vec3(l.x, l.z, l.y));
  s.dist = kInf;
  s.pdf = ambient_light_pdf(receiver, s.wi, n);
  // (Around +Y the value is pi / cos_y, as it always was: the same bits.)
  s.value = L.radiance * (receiver ? (s.pdf > 0.f ? 1.f / s.pdf : 0.f) : kPi / l.z);
  s.valid = s.pdf > 0.f;
  return s;
}

/// Whether ray r meets the front of area light L at some t in (r.tmin, tmax), with denom =
/// dot(r.d, L.direction) and the point's coordinates (su, sv) along the edges, in [-1/2, 1/2] on
/// the light; branch-free.
inline bool area_light_hit(const Light& L, const Ray& r, float tmax, float& t, float& denom, float& su, float& sv) {
  denom = glm::dot(r.d, L.direction);
  t = glm::dot(L.position - r.o, L.direction) / denom;
  const Vec3 q = r.o + t * r.d - L.position;
  su = glm::dot(q, L.edge_u) / glm::dot(L.edge_u, L.edge_u);
  sv = glm::dot(q, L.edge_v) / glm::dot(L.edge_v, L.edge_v);
  // denom < 0: one-sided, seen from the front.
  return (denom < 0.f) & (t > r.tmin) & (t < tmax) & !(std::fabs(su) > 0.5f) & !(std::fabs(sv) > 0.5f);
}

/// The light sample of an environment map's sample (EnvironmentMap::sample): direction wi,
/// radiance L, solid-angle pdf, 0 where the map gave none. Branch-free.
PT_FORCEINLINE LightSample environment_light_sample(const Vec3& wi, const Vec3& L, float pdf) {
  LightSample s;
  s.wi = wi;
  s.dist = kInf;
  s.pdf = pdf;
  s.valid = pdf > 0.f;
  s.value = select3(s.valid, L / pdf, Vec3(0.f));
  return s;
}

inline LightSample LightSet::mesh_sample(const Scene& scene, size_t k, const Vec3& p, float u1, float u2) const {
  Vec3 a, b, c;
  scene.tris.corners(mesh_tris[k], a, b, c);
  const Vec3 cr = glm::cross(b - a, c - a);
  const float area = 0.5f * glm::length(cr);
  float b1, b2;
  sample_triangle(u1, u2, b1, b2);
  const Vec3 q = (1.f - b1 - b2) * a + b1 * b + b2 * c;
  Vec3 nl = cr / (2.f * area);
  // A two-sided emitter shows p the side it is on (an edge-on p sees neither).
  nl = select3(mesh_two_sided[k] && glm::dot(p - q, nl) < 0.f, -nl, nl);
  const float prob = mesh_pick.prob(k);
  LightSample s = finite_light_sample(p, q, nl, mesh_radiance[k], prob / area, scene.offset_scale);
  s.valid = s.valid & (prob > 0.f) & (area > 0.f);
  return s;
}

inline LightSample LightSet::sample(const Scene& scene, const LightUnit& u, const Vec3& p, const Vec3& n, float u1, float u2,
                                    float u3) const {
  if (u.kind == LightUnit::Kind::environment) {
    float pdf = 0.f;
    Vec3 wi, L;
    env->sample(u1, u2, n, wi, pdf, L);
    return environment_light_sample(wi, L, pdf);
  }
  if (u.kind == LightUnit::Kind::mesh) {
    float t;
    return mesh_sample(scene, size_t(mesh_pick.find(u3, t)), p, u1, u2);
  }
  const Light& L = lights[size_t(u.light)];
  switch (L.kind) {
    case LightKind::Area: return area_light_sample(L, p, n, u1, u2, scene.offset_scale, product_area_sampling);
    case LightKind::Point: return point_light_sample(L, p);
    case LightKind::Directional: return directional_light_sample(L);
    case LightKind::Ambient: return ambient_light_sample(L, ambient_receiver, n, u1, u2);
    case LightKind::Triangle: break;
  }
  return LightSample{};
}

}  // namespace pt

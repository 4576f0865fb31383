#pragma once
// BSDFs: diffuse (albedo / pi, cosine-sampled), ideal mirror, smooth dielectric (glass,
// refraction) and the rough conductor (render/microfacet.hpp). One evaluation and one sampling
// routine per family; the shade stage's batches call them (render/stage_shade.cpp).
#include "core/math.hpp"
#include "render/microfacet.hpp"
#include "render/sampling.hpp"
#include "scene/scene.hpp"

namespace pt {

struct BsdfSample {
  Vec3 wi{0.f};
  Vec3 weight{0.f};  ///< f * |cos| / pdf
  float pdf = 0.f;   ///< solid-angle pdf of wi (unused for delta lobes)
  bool delta = false;
  bool valid = false;
};

/// The BSDF parameters the shade stage needs, resolved once per material.
struct ShadingMaterial {
  MaterialKind kind = MaterialKind::Diffuse;
  Vec3 albedo{0.f};
  Vec3 emission{0.f};
  Vec3 reflectance{0.f}, transmittance{0.f};
  float ior = 1.f;
  MicrofacetLobe lobe;  ///< Microfacet: the conductor
  bool emission_camera_only = false;
  bool emission_two_sided = false;  ///< Material::emission_two_sided, unless --one-sided-emitters
  bool is_delta() const { return kind == MaterialKind::Mirror || kind == MaterialKind::Glass || kind == MaterialKind::Refraction; }
  bool is_diffuse() const { return kind == MaterialKind::Diffuse; }
  /// A lobe that light samples can reach (f is a function, not a delta): diffuse or microfacet.
  bool samples_lights() const { return kind == MaterialKind::Diffuse || kind == MaterialKind::Microfacet; }
  bool emissive() const { return emission.x > 0.f || emission.y > 0.f || emission.z > 0.f; }
};

inline ShadingMaterial resolve_material(const Material& m, MicrofacetSampling sampling = MicrofacetSampling::Visible) {
  ShadingMaterial s;
  s.kind = m.kind;
  s.albedo = m.albedo;
  s.emission = m.emission;
  s.reflectance = m.reflectance;
  s.transmittance = m.transmittance;
  s.ior = m.ior > 0.f ? m.ior : 1.f;
  s.emission_camera_only = m.emission_camera_only;
  s.emission_two_sided = m.emission_two_sided;
  if (m.kind == MaterialKind::Emission) s.albedo = Vec3(0.f);
  if (m.kind == MaterialKind::Microfacet) {
    s.albedo = Vec3(0.f);
    // alpha below 1e-4 underflows D's exponent in float; such a surface is a mirror to the eye.
    s.lobe.alpha = std::fmin(std::fmax(m.alpha, 1e-4f), 4.f);
    s.lobe.eta = m.eta;
    s.lobe.k = m.k;
    s.lobe.sampling = sampling;
  }
  return s;
}

/// Direction w in the local frame of unit n (the frame to_world uses).
PT_FORCEINLINE Vec3 to_local(const Vec3& w, const Vec3& n) {
  Vec3 t, b;
  make_frame(n, t, b);
  return Vec3(glm::dot(w, t), glm::dot(w, b), glm::dot(w, n));
}

/// Diffuse f = albedo / pi (zero for light arriving from below the shading hemisphere).
inline Vec3 diffuse_f(const Vec3& albedo) { return albedo * kInvPi; }

/// f(wo, wi) and the solid-angle pdf with which sample_bsdf draws wi, for a non-delta lobe
/// (samples_lights()); wo and wi point away from the surface, n is the shading normal on wo's side.
struct BsdfEval {
  Vec3 f{0.f};
  float pdf = 0.f;
};
inline BsdfEval eval_bsdf(const ShadingMaterial& m, const Vec3& wo, const Vec3& wi, const Vec3& n) {
  BsdfEval e;
  if (m.kind == MaterialKind::Microfacet) {
    const Vec3 lo = to_local(wo, n), li = to_local(wi, n);
    e.f = m.lobe.f(lo, li);
    e.pdf = m.lobe.pdf(lo, li);
    return e;
  }
  const float c = glm::dot(wi, n);
  e.f = c > 0.f ? diffuse_f(m.albedo) : Vec3(0.f);
  e.pdf = cosine_hemisphere_pdf(c);
  return e;
}

/// The refracted direction's angle for incidence cos_i (> 0 on the side of eta_i) and eta =
/// eta_t / eta_i: sin^2 and cos of theta_t (cos 0 under total internal reflection).
struct Refracted {
  float sin2_t, cos_t;
  bool total_reflection() const { return sin2_t >= 1.f; }
};
inline Refracted refracted(float cos_i, float eta) {
  const float sin2_t = (1.f - cos_i * cos_i) / (eta * eta);
  return {sin2_t, std::sqrt(max_ignoring_nan(0.f, 1.f - sin2_t))};
}

/// Unpolarized Fresnel reflectance of a smooth dielectric, given refracted(cos_i, eta).
/// Branch-free (1 under total internal reflection), so the shade stage's loops vectorize it.
inline float fresnel_dielectric(float cos_i, float eta, const Refracted& t) {
  const float rs = (cos_i - eta * t.cos_t) / (cos_i + eta * t.cos_t);
  const float rp = (eta * cos_i - t.cos_t) / (eta * cos_i + t.cos_t);
  return t.total_reflection() ? 1.f : 0.5f * (rs * rs + rp * rp);
}
inline float fresnel_dielectric(float cos_i, float eta) { return fresnel_dielectric(cos_i, eta, refracted(cos_i, eta)); }

/// The mirror's sample: wo reflected about n, weighted by the reflectance.
inline BsdfSample mirror_sample(const Vec3& reflectance, const Vec3& wo, const Vec3& n) {
  BsdfSample s;
  s.wi = 2.f * glm::dot(wo, n) * n - wo;
  s.weight = reflectance;
  s.delta = s.valid = true;
  return s;
}

/// A smooth dielectric's sample: Glass reflects with probability F (u3 < F, weight reflectance)
/// and refracts otherwise (weight transmittance / eta^2); Refraction refracts unless the light is
/// totally reflected (weight 1). ior is eta_t / eta_i seen from the front; branch-free (both
/// directions made, one kept), so the shade stage's loops vectorize it.
template <bool Glass>
inline BsdfSample dielectric_sample(const Vec3& reflectance, const Vec3& transmittance, float ior, const Vec3& wo, const Vec3& n,
                                    bool front, float u3) {
  BsdfSample s;
  const float eta = front ? ior : 1.f / ior;  // eta_t / eta_i
  const float cos_i = glm::dot(wo, n);
  const Refracted rt = refracted(cos_i, eta);
  const float F = fresnel_dielectric(cos_i, eta, rt);
  const bool reflect = Glass ? (u3 < F) : (F >= 1.f);
  const Vec3 r = 2.f * cos_i * n - wo;
  const Vec3 t = glm::normalize(-wo / eta + (cos_i / eta - rt.cos_t) * n);
  s.wi = select3(reflect, r, t);
  // Radiance scales by 1/eta^2 across the interface (Veach 1997, 5.2).
  s.weight = select3(reflect, Glass ? reflectance : Vec3(1.f), transmittance / (eta * eta));
  s.delta = s.valid = true;
  return s;
}

/// The diffuse lobe's sample for the cosine-weighted local direction l (sample_cosine_hemisphere);
/// branch-free (the shade stage's batches vectorize it).
inline BsdfSample diffuse_sample(const Vec3& albedo, const Vec3& l, const Vec3& n) {
  BsdfSample s;
  s.wi = to_world(l, n);
  s.weight = albedo;  // (albedo/pi) cos / (cos/pi)
  s.pdf = cosine_hemisphere_pdf(glm::dot(s.wi, n));
  s.valid = l.z > 0.f;
  return s;
}

/// Sample the BSDF. wo points away from the surface; n is the shading normal on wo's side
/// (front = true when the ray arrived from the side the geometric normal points to).
inline BsdfSample sample_bsdf(const ShadingMaterial& m, const Vec3& wo, const Vec3& n, bool front, float u1, float u2, float u3) {
  BsdfSample s;
  switch (m.kind) {
    case MaterialKind::Diffuse: return diffuse_sample(m.albedo, sample_cosine_hemisphere(u1, u2), n);
    case MaterialKind::Microfacet: {
      Vec3 wi(0.f), weight(0.f);
      float pdf = 0.f;
      s.valid = m.lobe.sample(to_local(wo, n), u1, u2, wi, weight, pdf);
      s.wi = to_world(wi, n);
      s.weight = weight;
      s.pdf = pdf;
      return s;
    }
    case MaterialKind::Emission: return s;
    case MaterialKind::Mirror: return mirror_sample(m.reflectance, wo, n);
    case MaterialKind::Glass: return dielectric_sample<true>(m.reflectance, m.transmittance, m.ior, wo, n, front, u3);
    case MaterialKind::Refraction: return dielectric_sample<false>(m.reflectance, m.transmittance, m.ior, wo, n, front, u3);
  }
  return s;
}

}  // namespace pt

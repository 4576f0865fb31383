#pragma once
// Diffuse bounces aimed at specular spheres (--guide-specular Q). The caustics of the Cornell
// boxes are paths diffuse -> mirror or glass sphere -> light: next-event estimation cannot find
// them (the sphere blocks the shadow ray), and cosine sampling finds them only as often as the
// sphere's projected solid angle allows. With probability Q a diffuse vertex draws its BSDF
// direction uniformly in the cone of one of the scene's mirror, glass and refraction spheres
// (chosen in proportion to their solid angles), else by the cosine. The direction's pdf is the
// one-sample mixture of the two (Veach 1997, section 9.2.4), and it is what the throughput and
// every MIS weight that reads the BSDF's pdf use, so the estimate stays unbiased.
#include "core/math.hpp"
#include "render/bsdf.hpp"
#include "render/sampling.hpp"

namespace pt {

/// The most spheres the bounces aim at (the first ones of the scene's delta-material spheres).
inline constexpr int kGuideTargets = 4;

struct GuideTargets {
  int count = 0;
  float q = 0.f;  ///< the probability of aiming at one (0: off)
  float cx[kGuideTargets] = {}, cy[kGuideTargets] = {}, cz[kGuideTargets] = {}, r[kGuideTargets] = {};
};

/// The targets' cones seen from point p above shading normal n.
struct GuideCones {
  float ax[kGuideTargets], ay[kGuideTargets], az[kGuideTargets];  ///< unit axes
  float cos_max[kGuideTargets];                                   ///< cosine of the half-angle (above 1 for a target not aimed at)
  float cdf[kGuideTargets];                                       ///< cumulative choice probabilities
  float density = 0.f;  ///< the pdf of aiming at a cone, per cone a direction lies in: 1 / total solid angle
  float q = 0.f;        ///< the probability of aiming here (0 where no target can be aimed at)
};

/// Branch-free. A target is aimed at when p is outside it and its cone reaches above n's horizon.
PT_FORCEINLINE GuideCones guide_cones(const GuideTargets& t, const Vec3& p, const Vec3& n) {
  GuideCones c;
  float omega[kGuideTargets], total = 0.f;
  // (The loops over the targets unroll, so that the callers' loops over slots vectorize.)
#pragma GCC unroll 4
  for (int j = 0; j < kGuideTargets; ++j) {
    const Vec3 d(t.cx[j] - p.x, t.cy[j] - p.y, t.cz[j] - p.z);
    const float d2 = glm::dot(d, d), r2 = t.r[j] * t.r[j];
    const bool outside = (j < t.count) & (d2 > 1.0001f * r2);
    const float sin2 = outside ? r2 / d2 : 0.f;
    const float cm = std::sqrt(1.f - sin2);
    const Vec3 a = d * (outside ? 1.f / std::sqrt(d2) : 0.f);
    const bool ok = outside & (glm::dot(a, n) > -std::sqrt(sin2));
    omega[j] = ok ? 2.f * kPi * sin2 / (1.f + cm) : 0.f;  // 2 pi (1 - cos), without the cancellation
    c.ax[j] = a.x, c.ay[j] = a.y, c.az[j] = a.z;
    c.cos_max[j] = ok ? cm : 2.f;
    total += omega[j];
  }
  const float inv = total > 0.f ? 1.f / total : 0.f;
  float acc = 0.f;
#pragma GCC unroll 4
  for (int j = 0; j < kGuideTargets; ++j) {
    acc += omega[j] * inv;
    c.cdf[j] = acc;
  }
  c.density = inv;
  c.q = total > 0.f ? t.q : 0.f;
  return c;
}

/// The mixture's solid-angle pdf of direction wi (unit) at a vertex of shading normal n.
PT_FORCEINLINE float guided_pdf(const GuideCones& c, const Vec3& n, const Vec3& wi) {
  float in = 0.f;
#pragma GCC unroll 4
  for (int j = 0; j < kGuideTargets; ++j) in += (wi.x * c.ax[j] + wi.y * c.ay[j] + wi.z * c.az[j] >= c.cos_max[j]) ? 1.f : 0.f;
  return (1.f - c.q) * cosine_hemisphere_pdf(glm::dot(wi, n)) + c.q * c.density * in;
}

/// The diffuse lobe's guided sample: u3 < q aims at a cone (u3 / q picks it, (u1, u2) the
/// direction in it), else (u1, u2) draw the cosine as sample_cosine_hemisphere does. The weight is albedo cos / (pi pdf).
PT_FORCEINLINE BsdfSample guided_diffuse_sample(const GuideCones& c, const Vec3& albedo, const Vec3& n, float u1, float u2, float u3) {
  const bool aim = u3 < c.q;
  const float pick = c.q > 0.f ? u3 / c.q : 0.f;
  // The first cone whose cumulative probability exceeds pick (by selects: no indexed loads).
  Vec3 axis(c.ax[0], c.ay[0], c.az[0]);
  float cm = c.cos_max[0];
#pragma GCC unroll 4
  for (int k = 1; k < kGuideTargets; ++k) {
    const bool past = pick >= c.cdf[k - 1];
    axis = select3(past, Vec3(c.ax[k], c.ay[k], c.az[k]), axis);
    cm = past ? c.cos_max[k] : cm;
  }
  // Both draws share phi = 2 pi u2 (as sample_cosine_hemisphere draws it) and one frame: the
  // cone's axis or the normal. In the cone cos theta is uniform in [cos_max, 1] by u1, kept a hair
  // inside its edge so that guided_pdf counts the cone the direction was drawn in.
  cm = cm < 1.f ? cm : 1.f;
  float sp, cp;
  sincos_2pi(u2, sp, cp);
  const float ct_cone = 1.f - u1 * (1.f - cm) * (1.f - 0x1p-12f);
  const float z2 = 1.f - u1;
  const float ct = aim ? ct_cone : std::sqrt(z2 > 0.f ? z2 : 0.f);
  const float st = aim ? std::sqrt(std::max(0.f, 1.f - ct_cone * ct_cone)) : std::sqrt(u1);
  BsdfSample bs;
  bs.wi = to_world(Vec3(st * cp, st * sp, ct), select3(aim, axis, n));
  bs.pdf = guided_pdf(c, n, bs.wi);
  const float cos = glm::dot(bs.wi, n);
  bs.valid = (cos > 0.f) & (bs.pdf > 0.f);
  bs.weight = albedo * (bs.valid ? cos * kInvPi / bs.pdf : 0.f);
  return bs;
}

}  // namespace pt

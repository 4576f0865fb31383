#pragma once
// The rules of a path vertex (which bounces are recorded, who samples lights, MIS, roulette) and
// the branch-free pieces the shade stage's batches are made of (render/stage_shade.cpp), with the
// camera ray and the shadow-queue entry the other stages take from them.
#include "core/rng.hpp"
#include "render/stages.hpp"

namespace pt {

/// Survival probability of a path about to take bounce `depth` (>= 1) with throughput beta.
/// Throughput roulette never keeps a path with less than this probability: a path's weight grows at
/// most 20x at one roulette step, which bounds the variance a dim path can add.
inline constexpr float kMinSurvival = 0.05f;

inline float survival_probability(const RenderSettings& s, int depth, const Vec3& beta) {
  switch (s.rr) {
    case RouletteMode::Off: return 1.f;
    case RouletteMode::Fixed: return depth >= 2 ? 1.f - s.rr_termination : 1.f;
    case RouletteMode::Throughput:
      if (depth < s.rr_min_depth) return 1.f;
      // sqrt of the throughput (Cycles' rule, kernel/integrator/path_state.h: terminate a bit later
      // than the throughput says); from bounce 4 it lowers relMSE x rays (docs/convergence.md).
      return std::fmin(1.f, std::fmax(kMinSurvival, std::sqrt(max_component(beta))));
  }
  return 1.f;
}

/// MIS: light samples and BSDF samples are combined (power heuristic); not with -H, whose
/// hemisphere probes are the only estimator of direct light.
inline bool mis_enabled(const RenderSettings& s) { return s.mis && !s.hemisphere; }

/// Whether a ray of a path at this depth adds the emission it finds: a specular bounce's always,
/// a diffuse bounce's with MIS (weighted against the light samples that could have found it too).
inline bool sees_emitters(const RenderSettings& s, int depth, bool specular) { return specular || (mis_enabled(s) && depth > 0); }

/// Whether a vertex at this depth takes light samples (its surface being non-delta): there is
/// something to sample, and bounce depth + 1's light is recorded.
inline bool samples_lights(const StageContext& ctx, int depth) {
  return ctx.direct_enabled && depth + 1 <= ctx.settings->max_depth && bounce_recorded(*ctx.settings, depth + 1);
}

/// Whether a vertex at this depth traces a BSDF ray: a diffuse bounce while its next vertex can
/// still sample lights (below -m), a delta bounce up to -m itself (its next vertex sees emitters).
inline bool continues(const RenderSettings& s, int depth, bool delta) {
  return depth + 1 < s.max_depth || (delta && depth + 1 <= s.max_depth);
}

/// Two-sided shading: the geometric normal flipped to the side the ray d arrived from, and the
/// shading normal flipped into that hemisphere. Branch-free (the batches vectorize it).
inline void two_sided_normals(const Vec3& ng, const Vec3& ns, const Vec3& d, bool& front, Vec3& g, Vec3& n) {
  front = glm::dot(ng, d) < 0.f;
  g = select3(front, ng, -ng);
  n = select3(glm::dot(ns, g) < 0.f, -ns, ns);
}

/// Power heuristic (Veach 1997, sec. 9.2.4) for a sample of pdf a against a strategy of pdf b.
inline float power_heuristic(float a, float b) {
  const float a2 = a * a, b2 = b * b;
  return a2 > 0.f ? a2 / (a2 + b2) : 0.f;
}

/// What one light sample at a surface point queues: the shadow ray from `origin` and its
/// contribution beta * f * cos * w / n * value (w: the MIS weight when `mis`, the BSDF ray being
/// able to find the light too); ok false when it queues nothing. Branch-free, so that the shade
/// stage's loops over a batch vectorize it.
struct LightShadow {
  Ray ray;
  Vec3 contrib{0.f};
  bool ok = false;
};
/// f and bsdf_pdf: the BSDF's value and solid-angle pdf at ls.wi.
inline LightShadow light_sample_shadow(const LightSample& ls, const Vec3& origin, const Vec3& ng, const Vec3& ns, const Vec3& beta,
                                       const Vec3& f, float bsdf_pdf, int samples, bool mis) {
  LightShadow s;
  const float cos_s = glm::dot(ns, ls.wi);
  const Vec3 d = ls.target - origin;
  const float dist = glm::length(d);
  const bool finite = std::isfinite(ls.dist);
  s.ray.o = origin;
  s.ray.d = select3(finite, d / dist, ls.wi);
  s.ray.tmax = finite ? dist : kInf;
  const float ph = power_heuristic(float(samples) * ls.pdf, bsdf_pdf);
  const float w = (mis & !ls.delta) ? ph : 1.f;
  s.contrib = beta * f * (cos_s * (1.f / float(samples)) * w) * ls.value;
  s.ok = ls.valid & (cos_s > 0.f) & (glm::dot(ng, ls.wi) > 0.f) & (!finite | (dist > 0.f));
  return s;
}
/// The diffuse lobe's case (f constant, pdf cos / pi), which the shade stage's batches vectorize.
inline LightShadow light_sample_shadow(const LightSample& ls, const Vec3& origin, const Vec3& ng, const Vec3& ns, const Vec3& beta,
                                       const Vec3& f, int samples, bool mis) {
  return light_sample_shadow(ls, origin, ng, ns, beta, f, glm::dot(ns, ls.wi) * kInvPi, samples, mis);
}

/// The continuation a BSDF sample makes at surface point p (ng, ns on the arriving side): the ray,
/// the new throughput, the solid-angle pdf MIS needs (0 for delta lobes); ok false when the path
/// ends. Branch-free, shared like light_sample_shadow.
struct Continuation {
  Ray ray;
  Vec3 beta{0.f};
  float pdf = 0.f;
  bool ok = false;
};
inline Continuation bsdf_continuation(const BsdfSample& bs, const Vec3& p, const Vec3& ng, const Vec3& ns, const Vec3& beta,
                                      float offset_scale) {
  Continuation c;
  const float cos_g = glm::dot(bs.wi, ng);
  c.beta = beta * bs.weight;
  c.ray.o = offset_ray_origin(p, select3(cos_g > 0.f, ng, -ng), offset_scale);
  c.ray.d = bs.wi;
  c.pdf = bs.delta ? 0.f : bs.pdf;
  c.ok = bs.valid & (bs.delta | (cos_g > 0.f)) & any_positive(c.beta);
  return c;
}

/// The -H probe: what a hemisphere sample sees (area rectangle, front of an emitter, or sky).
inline Vec3 probe_radiance(const StageContext& ctx, const Ray& r, const Hit& h) {
  float tl;
  Vec3 Le;
  if (!ctx.lights->area_rects.empty() && ctx.lights->hit_area_light(r, h.valid() ? h.t : kInf, tl, Le)) return Le;
  if (!h.valid()) {
    const Vec3 env = ctx.lights->env ? ctx.lights->env->eval(glm::normalize(r.d)) : Vec3(0.f);
    return env + ((ctx.lights->has_ambient && r.d.y > 0.f) ? ctx.lights->ambient : Vec3(0.f));
  }
  const PrimId id{h.prim};
  uint32_t m = id.is_sphere() ? ctx.scene->spheres.material[id.index()] : ctx.scene->tris.material[id.index()];
  const ShadingMaterial& mat = ctx.materials[m];
  if (mat.emission_camera_only || !any_positive(mat.emission)) return Vec3(0.f);
  SurfacePoint sp = surface_point(*ctx.scene, r, h);
  return (mat.emission_two_sided || glm::dot(sp.ng, r.d) < 0.f) ? mat.emission : Vec3(0.f);
}

}  // namespace pt

namespace pt {

/// What a -H hemisphere probe with closest hit h adds: its contribution times the emitted radiance found.
inline Vec3 probe_contribution(const StageContext& ctx, const Ray& r, const Hit& h, const Vec3& contrib) {
  const Vec3 Le = probe_radiance(ctx, r, h);
  return any_positive(Le) ? contrib * Le : Vec3(0.f);
}

/// What one shadow-queue entry adds: the contribution when the light sample is unoccluded, or,
/// with -H, the contribution times what the hemisphere probe finds.
inline Vec3 trace_shadow_entry(const StageContext& ctx, const Ray& r, const Vec3& contrib, TraceCounters& c) {
  if (ctx.settings->hemisphere) return probe_contribution(ctx, r, ctx.tree.closest(r, c), contrib);
  return ctx.tree.occluded(r, c) ? Vec3(0.f) : contrib;
}

/// Pinhole camera ray through pixel (x, y) at the offset (jx, jy) in [0,1)^2 drawn for it, warped
/// by the pixel filter (bh: Blackman-Harris); inline and branch-free for a known filter, so the
/// generate stage's batch vectorizes it.
inline Ray pinhole_camera_ray(const Camera& cam, int width, int height, bool bh, float x, float y, float jx, float jy) {
  if (bh) {
    const BlackmanHarrisTable& t = blackman_harris_table();
    jx = 0.5f + t.sample(jx);
    jy = 0.5f + t.sample(jy);
  }
  const float sx = (x + jx) / float(width);
  // Row 0 is the top of the image; the sensor's (0,0) is bottom-left.
  const float sy = 1.f - (y + jy) / float(height);
  return cam.generate_ray(sx, sy);
}

/// Camera ray of (pixel, sample): offset inside the pixel (pixel filter), optional thin lens.
inline Ray camera_ray(const StageContext& ctx, uint32_t pixel, uint32_t sample) {
  const RenderSettings& settings = *ctx.settings;
  const PixelSampler rng = PixelSampler::make(settings.sampler, settings.seed, pixel, sample);
  const int x = int(pixel % uint32_t(settings.width)), y = int(pixel / uint32_t(settings.width));
  float jx, jy;
  rng.get2(0, kSlotPixelX, jx, jy);
  Ray r = pinhole_camera_ray(*ctx.camera, settings.width, settings.height, settings.filter == PixelFilter::BlackmanHarris, float(x),
                             float(y), jx, jy);
  if (settings.lens_radius > 0.f) {
    // Thin lens: focus plane at focal_distance along the view axis.
    const Vec3 view = -ctx.camera->c2w[2];
    const float ft = settings.focal_distance / glm::dot(r.d, view);
    const Vec3 focus = r.o + ft * r.d;
    float lu, lv;
    rng.get2(0, kSlotLensU, lu, lv);
    const Vec2 d = sample_concentric_disk(lu, lv) * settings.lens_radius;
    r.o = r.o + d.x * ctx.camera->c2w[0] + d.y * ctx.camera->c2w[1];
    r.d = glm::normalize(focus - r.o);
  }
  return r;
}

}  // namespace pt

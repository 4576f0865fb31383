#pragma once
// Shading of one path vertex, shared by the wavefront shade stage and the per-path baseline so
// both integrators run the same kernels and draw the same random numbers.
#include "core/rng.hpp"
#include "render/stages.hpp"

namespace pt {

/// Survival probability of a path about to take bounce `depth` (>= 1) with throughput beta.
inline float survival_probability(const RenderSettings& s, int depth, const Vec3& beta) {
  switch (s.rr) {
    case RouletteMode::Off: return 1.f;
    case RouletteMode::Fixed: return depth >= 2 ? 1.f - s.rr_termination : 1.f;
    case RouletteMode::Throughput:
      if (depth < s.rr_min_depth) return 1.f;
      return std::fmin(1.f, std::fmax(0.05f, max_component(beta)));
  }
  return 1.f;
}

/// ShadowSink(Ray, Vec3 contribution); NextSink(Ray) queues the continuation (path state already
/// updated: throughput, depth, specular flag).
template <class ShadowSink, class NextSink>
inline void shade_vertex(const StageContext& ctx, const Ray& ray, const Hit& hit, uint32_t p, PathQueue& paths,
                         ShadowSink&& shadow, NextSink&& next) {
  const RenderSettings& S = *ctx.settings;
  const int depth = paths.depth[p];
  const bool spec = paths.specular[p] != 0;
  const Vec3 beta = paths.beta(p);
  const uint64_t key = sample_key(S.seed, paths.pixel[p], paths.sample[p]);

  // After a specular bounce the light-list rectangles and the ambient sky are visible.
  if (spec) {
    float tl;
    Vec3 Le;
    if (!ctx.lights->area_rects.empty() && ctx.lights->hit_area_light(ray, hit.valid() ? hit.t : kInf, tl, Le)) {
      if (bounce_recorded(S, depth)) paths.add_radiance(p, beta * Le);
      return;
    }
  }
  if (!hit.valid()) {
    if (spec && ctx.lights->has_ambient && ray.d.y > 0.f && bounce_recorded(S, depth))
      paths.add_radiance(p, beta * ctx.lights->ambient);
    return;
  }
  const SurfacePoint sp = surface_point(*ctx.scene, ray, hit);
  const ShadingMaterial& mat = ctx.materials[sp.material];
  const bool front = glm::dot(sp.ng, ray.d) < 0.f;
  const Vec3 ng = front ? sp.ng : -sp.ng;  // two-sided: the side the ray arrived from
  Vec3 ns = sp.ns;
  if (glm::dot(ns, ng) < 0.f) ns = -ns;

  if (mat.emission.x > 0.f || mat.emission.y > 0.f || mat.emission.z > 0.f) {
    const bool seen = depth == 0 ? (front || mat.emission_camera_only) : (spec && front && !mat.emission_camera_only);
    if (seen && bounce_recorded(S, depth)) paths.add_radiance(p, beta * mat.emission);
  }
  if (depth + 1 > S.max_depth) return;
  const Vec3 wo = -glm::normalize(ray.d);

  if (mat.has_diffuse() && ctx.direct_enabled && bounce_recorded(S, depth + 1)) {
    const Vec3 f = diffuse_f(mat);
    const Vec3 origin = offset_ray_origin(sp.p, ng, ctx.offset_scale);
    if (!S.hemisphere) {
      uint32_t slot = kSlotLightBase;
      for (const LightUnit& u : ctx.lights->units) {
        const float inv_n = 1.f / float(u.samples);
        for (int j = 0; j < u.samples; ++j, slot += 3) {
          LightSample ls = ctx.lights->sample(*ctx.scene, u, sp.p, rand_at(key, depth, slot),
                                              rand_at(key, depth, slot + 1), rand_at(key, depth, slot + 2));
          if (!ls.valid) continue;
          const float cos_s = glm::dot(ns, ls.wi);
          if (!(cos_s > 0.f) || !(glm::dot(ng, ls.wi) > 0.f)) continue;
          Ray sr;
          sr.o = origin;
          if (std::isfinite(ls.dist)) {
            Vec3 d = ls.target - origin;
            float dist = glm::length(d);
            if (!(dist > 0.f)) continue;
            sr.d = d / dist;
            sr.tmax = dist;
          } else {
            sr.d = ls.wi;
            sr.tmax = kInf;
          }
          shadow(sr, beta * f * (cos_s * inv_n) * ls.value);
        }
      }
    } else {
      const float inv_n = 1.f / float(ctx.probe_count);
      for (int j = 0; j < ctx.probe_count; ++j) {
        uint32_t slot = kSlotLightBase + 2 * uint32_t(j);
        Vec3 l = sample_uniform_hemisphere(rand_at(key, depth, slot), rand_at(key, depth, slot + 1));
        Vec3 wi = to_world(l, ns);
        if (!(glm::dot(wi, ng) > 0.f) || !(l.z > 0.f)) continue;
        Ray pr;
        pr.o = origin;
        pr.d = wi;
        shadow(pr, beta * f * (l.z / kUniformHemispherePdf * inv_n));
      }
    }
  }

  const bool can_continue = depth + 1 < S.max_depth || (mat.is_delta() && depth + 1 <= S.max_depth);
  if (!can_continue) return;
  BsdfSample bs = sample_bsdf(mat, wo, ns, front, rand_at(key, depth, kSlotBsdf0), rand_at(key, depth, kSlotBsdf1),
                              rand_at(key, depth, kSlotBsdf2));
  if (!bs.valid) return;
  const float cos_g = glm::dot(bs.wi, ng);
  if (!bs.delta && !(cos_g > 0.f)) return;
  const Vec3 nb = beta * bs.weight;
  if (!(max_component(nb) > 0.f)) return;
  Ray nr;
  nr.o = offset_ray_origin(sp.p, cos_g > 0.f ? ng : -ng, ctx.offset_scale);
  nr.d = bs.wi;
  paths.set_beta(p, nb);
  paths.depth[p] = uint16_t(depth + 1);
  paths.specular[p] = bs.delta ? 1 : 0;
  next(nr);
}

/// The -H probe: what a hemisphere sample sees (area rectangle, front of an emitter, or sky).
inline Vec3 probe_radiance(const StageContext& ctx, const Ray& r, const Hit& h) {
  float tl;
  Vec3 Le;
  if (!ctx.lights->area_rects.empty() && ctx.lights->hit_area_light(r, h.valid() ? h.t : kInf, tl, Le)) return Le;
  if (!h.valid()) return (ctx.lights->has_ambient && r.d.y > 0.f) ? ctx.lights->ambient : Vec3(0.f);
  uint32_t m = (h.prim & kSphereBit) ? ctx.scene->spheres.material[h.prim & ~kSphereBit] : ctx.scene->tris.material[h.prim];
  const ShadingMaterial& mat = ctx.materials[m];
  if (mat.emission_camera_only || !(max_component(mat.emission) > 0.f)) return Vec3(0.f);
  SurfacePoint sp = surface_point(*ctx.scene, r, h);
  return glm::dot(sp.ng, r.d) < 0.f ? mat.emission : Vec3(0.f);
}

}  // namespace pt

namespace pt {

/// Russian roulette for path p about to trace its continuation; false: the path ends here.
inline bool roulette_survives(const StageContext& ctx, uint32_t p, PathQueue& paths) {
  const RenderSettings& S = *ctx.settings;
  const int depth = paths.depth[p];
  const Vec3 beta = paths.beta(p);
  const float q = survival_probability(S, depth, beta);
  if (q >= 1.f) return true;
  const uint64_t key = sample_key(S.seed, paths.pixel[p], paths.sample[p]);
  if (rand_at(key, uint32_t(depth), kSlotRoulette) >= q) return false;
  paths.set_beta(p, beta / q);
  return true;
}

/// Camera ray of (pixel, sample): uniform offset inside the pixel, optional thin lens.
inline Ray camera_ray(const StageContext& ctx, uint32_t pixel, uint32_t sample) {
  const RenderSettings& S = *ctx.settings;
  const uint64_t key = sample_key(S.seed, pixel, sample);
  const int x = int(pixel % uint32_t(S.width)), y = int(pixel / uint32_t(S.width));
  const float sx = (float(x) + rand_at(key, 0, kSlotPixelX)) / float(S.width);
  // Row 0 is the top of the image; the sensor's (0,0) is bottom-left.
  const float sy = 1.f - (float(y) + rand_at(key, 0, kSlotPixelY)) / float(S.height);
  Ray r = ctx.camera->generate_ray(sx, sy);
  if (S.lens_radius > 0.f) {
    // Thin lens: focus plane at focal_distance along the view axis.
    const Vec3 view = -ctx.camera->c2w[2];
    const float ft = S.focal_distance / glm::dot(r.d, view);
    const Vec3 focus = r.o + ft * r.d;
    const Vec2 d = sample_concentric_disk(rand_at(key, 0, kSlotLensU), rand_at(key, 0, kSlotLensV)) * S.lens_radius;
    r.o = r.o + d.x * ctx.camera->c2w[0] + d.y * ctx.camera->c2w[1];
    r.d = glm::normalize(focus - r.o);
  }
  return r;
}

}  // namespace pt

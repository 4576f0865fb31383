// shade, its light samples: per block of kLightBlock samples of every light-sampling slot, the
// numbers, each light kind's samples with the BSDF's value and MIS weight (a loop per kind and
// class), and the shadow rays sample by sample in slot order. The rest of the batch is in
// render/stage_shade.cpp.
#include "render/shade_batch.hpp"

#include <type_traits>

namespace pt {

/// Light samples [k0, k1) of every light-sampling slot (or -H probes), into the block's rows.
void ShadeBatch::light_block(size_t k0, size_t k1) {
  const size_t b = begin_[kDiffuse], e = begin_[kMirror];
  for (size_t k = k0; k < k1; ++k) {
    const size_t kb = k - k0;
    // Light sample k draws the pair at slot kSlotLightBase + 3k and, for the mesh light, a third
    // number picking the triangle; -H probe k the pair at kSlotLightBase + 2k.
    const uint32_t slot = uint32_t(kSlotLightBase + (settings_.hemisphere ? 2 : 3) * k);
    draw2(slot, b, e, lrow(kb, kLU1), lrow(kb, kLU2));
    if (settings_.hemisphere) {
      probes(kb, b, e);
      continue;
    }
    const LightUnit& u = lights_.units[pairs_[k].unit];
    if (u.kind == LightUnit::Kind::mesh) draw1(slot + 2, b, e, lrow(kb, kLU3));
    if (u.kind == LightUnit::Kind::list && (k == k0 || pairs_[k].index == 0)) {
      const Light& L = lights_.lights[u.light];
      // Product sampling's corner weights depend on the point and the light only: once per
      // point for all of the light's samples in the block.
      if (L.kind == LightKind::Area && lights_.product_area_sampling) area_weights(L, b, e);
    }
    light_sample(u, kb, b, e);
  }
}

/// area_light_weights of light L at the points of slots [b, e), into rows W0..W3.
void ShadeBatch::area_weights(const Light& L, size_t b, size_t e) {
  PT_ROWS
  PT_SLOTS
#pragma GCC ivdep
  for (size_t s = b; s < e; ++s) {
    float w[4];
    area_light_weights(L, Vec3(rPx[s], rPy[s], rPz[s]), Vec3(rNsx[s], rNsy[s], rNsz[s]), w);
    rW0[s] = w[0];
    rW1[s] = w[1];
    rW2[s] = w[2];
    rW3[s] = w[3];
  }
}

/// Block sample kb of unit u at slots [b, e): the light's kind is the same for the whole loop,
/// so the dispatch is outside it; each class's BSDF is evaluated over its own range.
void ShadeBatch::light_sample(const LightUnit& u, size_t kb, size_t b, size_t e) {
  const float scale = ctx_.scene->offset_scale;
  const float* __restrict u1 = lrow(kb, kLU1);
  const float* __restrict u2 = lrow(kb, kLU2);
  const float* __restrict u3 = lrow(kb, kLU3);
  PT_ROWS
  PT_SLOTS
  auto each = [&](auto sample) { shadows_of(u.samples, kb, b, e, sample); };
  if (u.kind == LightUnit::Kind::environment) {
    // The map's samples over the batch for the slots' shading normals, then each slot's
    // LightSample from the rows.
    lights_.env->sample(e - b, u1 + b, u2 + b, {rNsx + b, rNsy + b, rNsz + b},
                        {rEnvX + b, rEnvY + b, rEnvZ + b, rEnvR + b, rEnvG + b, rEnvB + b, rEnvPdf + b});
    each([=](size_t s, const Vec3&, const Vec3&) {
      return environment_light_sample(Vec3(rEnvX[s], rEnvY[s], rEnvZ[s]), Vec3(rEnvR[s], rEnvG[s], rEnvB[s]), rEnvPdf[s]);
    });
    return;
  }
  if (u.kind == LightUnit::Kind::mesh) {
    // The triangles drawn over the batch (the guide table's lanes), then each slot's sample of its
    // triangle.
    lights_.mesh_pick.find(e - b, u3 + b, iCell + b);
    const Scene& scene = *ctx_.scene;
    const LightSet* lights = &lights_;
    const int32_t* __restrict cell = iCell;
    each([=, &scene](size_t s, const Vec3& p, const Vec3&) { return lights->mesh_sample(scene, size_t(cell[s]), p, u1[s], u2[s]); });
    return;
  }
  const Light L = lights_.lights[u.light];
  switch (L.kind) {
    case LightKind::Area:
      if (lights_.product_area_sampling)
        each([=](size_t s, const Vec3& p, const Vec3&) {
          const float w[4] = {rW0[s], rW1[s], rW2[s], rW3[s]};
          return area_light_sample_weighted(L, p, w, u1[s], u2[s], scale);
        });
      else
        each([=](size_t s, const Vec3& p, const Vec3&) { return area_light_point(L, p, u1[s], u2[s], 1.f, scale); });
      break;
    case LightKind::Point: each([=](size_t, const Vec3& p, const Vec3&) { return point_light_sample(L, p); }); break;
    case LightKind::Directional: each([=](size_t, const Vec3&, const Vec3&) { return directional_light_sample(L); }); break;
    case LightKind::Ambient: {
      const bool receiver = lights_.ambient_receiver;
      each([=](size_t s, const Vec3&, const Vec3& ns) { return ambient_light_sample(L, receiver, ns, u1[s], u2[s]); });
      break;
    }
    case LightKind::Triangle: break;  // never a light-list unit: emissive triangles are the mesh light
  }
}

/// light_sample_shadow of each slot's light sample (sample(s, p, ns)) into the block's rows:
/// the diffuse range with f = albedo / pi, the microfacet range with the lobes of its rows (both
/// vectorized for most light kinds). `sample` by value: through a reference g++ read the row
/// pointers it captures once per lane, every row a gather.
template <class SampleFn>
void ShadeBatch::shadows_of(int samples, size_t kb, size_t b, size_t e, SampleFn sample) {
  const bool mis = mis_enabled(settings_);
  PT_ROWS
  PT_SLOTS
  const BlockRows out = block_rows(kb);
  const uint8_t* __restrict can_light = iCanLight;
  const uint8_t* __restrict cont = iCanContinue;
  // A sample that adds nothing (a black light, a lobe that is zero there) traces no shadow ray.
  auto store = [=](size_t s, const LightShadow& sh) {
    out.store(s, (can_light[s] != 0) & sh.ok & any_positive(sh.contrib), sh.ray.d, sh.ray.tmax, sh.contrib);
  };
  const size_t md = std::min(e, begin_[kMicrofacet]);
  // The diffuse range: the BSDF's pdf of the light's direction is cos / pi, or the guided
  // mixture's where diffuse bounces aim at the specular spheres (render/guiding.hpp).
  const GuideTargets guide = ctx_.guide;
  auto diffuse = [&](auto guided) {
  // The rows are distinct arrays of one scratch; g++ cannot prove it.
#pragma GCC ivdep
    for (size_t s = b; s < md; ++s) {
      const Vec3 p(rPx[s], rPy[s], rPz[s]), ng(rNgx[s], rNgy[s], rNgz[s]), ns(rNsx[s], rNsy[s], rNsz[s]);
      const LightSample ls = sample(s, p, ns);
      float pdf;
      if constexpr (decltype(guided)::value)
        pdf = guided_pdf(guide_cones(guide, p, ns), ns, ls.wi);
      else
        pdf = glm::dot(ns, ls.wi) * kInvPi;
      store(s, light_sample_shadow(ls, Vec3(rSox[s], rSoy[s], rSoz[s]), ng, ns, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]),
                                   diffuse_f(Vec3(rAlbR[s], rAlbG[s], rAlbB[s])), pdf, samples, mis & (cont[s] != 0)));
    }
  };
  if (guide.q > 0.f)
    diffuse(std::true_type{});
  else
    diffuse(std::false_type{});
  // The microfacet range: the lobes from their rows, whose f and pdf are branch-free; this loop
  // vectorizes too.
  const MicrofacetSampling mode = settings_.microfacet_sampling;
#pragma GCC ivdep
  for (size_t s = md; s < e; ++s) {
    const Vec3 p(rPx[s], rPy[s], rPz[s]), ng(rNgx[s], rNgy[s], rNgz[s]), ns(rNsx[s], rNsy[s], rNsz[s]);
    const LightSample ls = sample(s, p, ns);
    const MicrofacetLobe lobe{rMfAlpha[s], Vec3(rMfEtaR[s], rMfEtaG[s], rMfEtaB[s]), Vec3(rMfKR[s], rMfKG[s], rMfKB[s]), mode};
    const Vec3 lo = to_local(Vec3(rWox[s], rWoy[s], rWoz[s]), ns), li = to_local(ls.wi, ns);
    store(s, light_sample_shadow(ls, Vec3(rSox[s], rSoy[s], rSoz[s]), ng, ns, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]), lobe.f(lo, li),
                                 lobe.pdf(lo, li), samples, mis & (cont[s] != 0)));
  }
}

/// -H probe kb of slots [b, e): a uniform hemisphere direction around the shading normal and
/// the contribution beta f cos / pdf over the probe count (the shadow stage multiplies it by the
/// emitted radiance the probe finds).
void ShadeBatch::probes(size_t kb, size_t b, size_t e) {
  const float inv_n = 1.f / float(ctx_.probe_count);
  PT_ROWS
  PT_SLOTS
  const float* __restrict u1 = lrow(kb, kLU1);
  const float* __restrict u2 = lrow(kb, kLU2);
  const BlockRows out = block_rows(kb);
  const uint8_t* __restrict can_light = iCanLight;
  const size_t md = std::min(e, begin_[kMicrofacet]);
  for (size_t s = b; s < e; ++s) {
    const Vec3 ng(rNgx[s], rNgy[s], rNgz[s]), ns(rNsx[s], rNsy[s], rNsz[s]);
    const Vec3 l = sample_uniform_hemisphere(u1[s], u2[s]);
    const Vec3 wi = to_world(l, ns);
    const bool ok = (can_light[s] != 0) & (glm::dot(wi, ng) > 0.f) & (l.z > 0.f);
    Vec3 f = diffuse_f(Vec3(rAlbR[s], rAlbG[s], rAlbB[s]));
    if (s >= md && ok) f = eval_bsdf(material(s), Vec3(rWox[s], rWoy[s], rWoz[s]), wi, ns).f;
    const Vec3 c = Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * f * (l.z / kUniformHemispherePdf * inv_n);
    out.store(s, ok & any_positive(c), wi, kInf, c);  // a probe that can add nothing is not traced
  }
}

/// The block's shadow rays, sample by sample, each sample's in slot order.
void ShadeBatch::push_shadows(size_t nk, size_t m, ShadowQueue& q) {
  PT_ROWS
  PT_SLOTS
  q.ensure_room(m * nk);
  size_t n = q.count;
  float *ox = q.ox.data(), *oy = q.oy.data(), *oz = q.oz.data(), *dx = q.dx.data(), *dy = q.dy.data(), *dz = q.dz.data();
  float *tmax = q.tmax.data(), *cr = q.cr.data(), *cg = q.cg.data(), *cb = q.cb.data();
  uint32_t* path = q.path.data();
  // Sample by sample, then slot by slot: a path's samples stay in their order (the shadow stage
  // adds them to its radiance in queue order), and neighbouring pixels' rays toward one light
  // sample stay together. Branch-free appends (every entry written, the count advanced by
  // whether it is kept): which light samples pass is not predictable.
  const size_t b = begin_[kDiffuse], e = begin_[kMirror];
  const uint8_t* __restrict can = iCanLight;
  const uint32_t* __restrict path_row = iPath;
  for (size_t kb = 0; kb < nk; ++kb) {
    // The block's rows at constant offsets from one base (as gather_corners' rows): a pointer per
    // row does not fit in registers beside the queue's eleven.
    const float* __restrict block = lrow(kb, 0);
    auto at = [=](uint32_t r, size_t s) { return block[size_t(r) * kRayChunk + s]; };
    const uint8_t* __restrict ok = sc_.light_ok.data() + kb * kRayChunk;
    for (size_t s = b; s < e; ++s) {
      ox[n] = rSox[s];
      oy[n] = rSoy[s];
      oz[n] = rSoz[s];
      dx[n] = at(kLDx, s);
      dy[n] = at(kLDy, s);
      dz[n] = at(kLDz, s);
      tmax[n] = at(kLTmax, s);
      cr[n] = at(kLCr, s);
      cg[n] = at(kLCg, s);
      cb[n] = at(kLCb, s);
      path[n] = path_row[s];
      n += size_t(can[s] & ok[s]);
    }
  }
  q.count = n;
}

}  // namespace pt

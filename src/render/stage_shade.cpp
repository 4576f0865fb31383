// shade: every vertex of a chunk in SoA batches. The chunk's entries are sorted by what shades them
// (a miss, or the hit material's BSDF kind) into dense ranges of slots, as pbrt-v4's wavefront
// keeps one queue per material; each step below is a loop over a range. Both integrators run it:
// the wavefront over its queues, the per-path loop over a batch of one path.
#include "render/shade_batch.hpp"

#include <algorithm>
#include <type_traits>

namespace pt {

void ShadeBatch::shade(const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m, RayQueue& next,
                       ShadowQueue& shadows) {
  classify(hits, i0, m);
  gather(rays, hits, paths, i0, m);
  if (!lights_.area_rects.empty()) lights_in_front(rays, hits, paths, i0, m);
  const size_t hb = begin_[kDiffuse];
  misses(paths, hb);
  if (hb == m) return;
  surfaces(hb, m);
  emission(hits, i0, paths);
  bsdf_samples();
  continuations(hb, begin_[kEmitterOnly]);
  if (ctx_.direct_enabled && hb < begin_[kMirror])
    for (size_t k0 = 0; k0 < samples_; k0 += kLightBlock) {
      const size_t k1 = std::min(samples_, k0 + kLightBlock);
      light_block(k0, k1);
      push_shadows(k1 - k0, m, shadows);
    }
  push_continuations(paths, m, next);
}

/// Slots by class (the hit materials the intersect stage wrote): a stable partition of the chunk's
/// entries, so a class keeps queue order.
void ShadeBatch::classify(const HitQueue& hits, size_t i0, size_t m) {
  PT_SLOTS
  const uint32_t* __restrict material = hits.material.data() + i0;
  const uint32_t* __restrict prims = hits.prim.data() + i0;
  const ShadingMaterial* __restrict materials = ctx_.materials.data();
  uint8_t* __restrict cls = sc_.cls.data();
  uint32_t present = 0;  // a bit per class that occurs
  static_assert(kMiss == 0);
  for (size_t j = 0; j < m; ++j) {
    // Branch-free (misses and hits interleave unpredictably): a miss's material is 0, a valid
    // read, and its class is masked to kMiss.
    const uint32_t c = uint32_t(shade_class(materials[material[j]].kind)) * uint32_t(prims[j] != kNoHit);
    cls[j] = uint8_t(c);
    present |= 1u << c;
  }
  // Each class that occurs by a branch-free pass over the chunk, its position in a register (a
  // counter per class in memory makes every entry wait on the last one's store).
  uint32_t* __restrict entry = iEntry;
  size_t pos = 0;
  for (uint32_t c = 0; c < kClasses; ++c) {
    begin_[c] = pos;
    if (!(present >> c & 1u)) continue;
    for (size_t j = 0; j < m; ++j) {
      entry[pos] = uint32_t(j);
      pos += cls[j] == c;
    }
  }
  begin_[kClasses] = pos;
}

namespace {

/// One row copied by an index: dst[s] = src[index[s]].
template <class T>
struct RowCopy {
  const T* src;
  T* dst;
};

/// Every row's copy for s in [0, m): one loop, the index read once per slot, a load and a store
/// per element. Not vectorized: AVX-512's gathers cost more on Zen (CBbunny's shade share 33.9%
/// -> 33.3% without them, 32.5% -> 32.1% with the rows in one loop). Not inlined, so that the
/// attribute holds.
template <class... T>
[[gnu::noinline, gnu::optimize("no-tree-vectorize")]] void gather_rows(const uint32_t* __restrict index, int m, RowCopy<T>... rows) {
  for (int s = 0; s < m; ++s) {
    const int i = int(index[s]);
    ((rows.dst[s] = rows.src[i]), ...);
  }
}

/// The materials' albedos of slots [0, m) into three rows (scalar, as gather_rows).
[[gnu::noinline, gnu::optimize("no-tree-vectorize")]] void gather_albedo(const uint32_t* __restrict material,
                                                                         const ShadingMaterial* __restrict materials, float* __restrict r,
                                                                         float* __restrict g, float* __restrict b, int m) {
  for (int s = 0; s < m; ++s) store3(r, g, b, size_t(s), materials[material[s]].albedo);
}

}  // namespace

/// The flags of the vertex rules for slots [s0, s1), all of one depth: sees (by the bounce that
/// made the ray), alive, and by class range whether it takes light samples and continues.
void ShadeBatch::vertex_flags(const DepthRules& rules, size_t s0, size_t s1) {
  PT_SLOTS
  const uint8_t* __restrict specular = iSpecular;
  uint8_t* __restrict sees = iSees;
  const uint8_t sees_specular = rules.sees_specular, sees_diffuse = rules.sees_diffuse;
  for (size_t s = s0; s < s1; ++s) sees[s] = specular[s] != 0 ? sees_specular : sees_diffuse;
  std::fill(iAlive + s0, iAlive + s1, uint8_t(1));
  // Misses neither take light samples nor continue; the diffuse and microfacet ranges take light
  // samples, the mirror, glass and refraction ranges (delta lobes) do not; emitter-only hits end.
  auto fill = [&](uint8_t* row, size_t b, size_t e, bool v) {
    b = std::max(b, s0), e = std::min(e, s1);
    if (b < e) std::fill(row + b, row + e, uint8_t(v));
  };
  const size_t hits = begin_[kDiffuse], lights_end = begin_[kMirror], delta_end = begin_[kEmitterOnly];
  fill(iCanLight, s0, s1, false);
  fill(iCanLight, hits, lights_end, rules.light);
  fill(iCanContinue, s0, s1, false);
  fill(iCanContinue, hits, lights_end, rules.continue_diffuse);
  fill(iCanContinue, lights_end, delta_end, rules.continue_delta);
}

/// Rays, hits, path state and primitives into the slots: row by row where the entry or the path
/// picks the element, then the rules' flags, the spheres and the materials.
void ShadeBatch::gather(const RayQueue& rays, const HitQueue& hits, const PathQueue& paths, size_t i0, size_t m) {
  const SphereSoA& spheres = ctx_.scene->spheres;
  PT_ROWS
  PT_SLOTS
  const int n = int(m);
  using F = RowCopy<float>;
  using U = RowCopy<uint32_t>;
  gather_rows(iEntry, n, F{rays.dx.data() + i0, rDx}, F{rays.dy.data() + i0, rDy}, F{rays.dz.data() + i0, rDz}, F{hits.b1.data() + i0, rB1},
              F{hits.b2.data() + i0, rB2}, U{rays.path.data() + i0, iPath}, U{hits.prim.data() + i0, iPrim},
              U{hits.material.data() + i0, iMaterial});
  // The origin and hit distance only for the spheres' surface points (the light-list rectangles
  // and emission read them from the queues).
  if (spheres.size() > 0)
    gather_rows(iEntry, n, F{rays.ox.data() + i0, rOx}, F{rays.oy.data() + i0, rOy}, F{rays.oz.data() + i0, rOz},
                F{hits.t.data() + i0, rT});
  gather_rows(iPath, n, F{paths.beta_r.data(), rBetaR}, F{paths.beta_g.data(), rBetaG}, F{paths.beta_b.data(), rBetaB},
              U{paths.pixel.data(), iPixel}, U{paths.sample.data(), iSample}, U{paths.depth.data(), iBounce},
              RowCopy<uint8_t>{paths.specular.data(), iSpecular});
  // The vertex rules by runs of one depth (a wavefront queue holds one).
  for (size_t s0 = 0; s0 < m;) {
    const uint32_t depth = iBounce[s0];
    size_t s1 = s0 + 1;
    while (s1 < m && iBounce[s1] == depth) ++s1;
    vertex_flags(DepthRules(ctx_, int(depth)), s0, s1);
    s0 = s1;
  }
  const uint32_t* __restrict prim = iPrim;
  uint8_t* __restrict sphere = iSphere;
  if (spheres.size() > 0) {
    for (size_t s = 0; s < m; ++s) sphere[s] = uint8_t((prim[s] != kNoHit) & ((prim[s] & kSphereBit) != 0));
    for (size_t s = 0; s < m; ++s) {
      if (!sphere[s]) continue;
      const uint32_t k = PrimId{prim[s]}.index();
      rAx[s] = spheres.cx[k];
      rAy[s] = spheres.cy[k];
      rAz[s] = spheres.cz[k];
      rRad[s] = spheres.r[k];
    }
  } else
    std::fill(sphere, sphere + m, uint8_t(0));
  const ShadingMaterial* __restrict materials = ctx_.materials.data();
  gather_albedo(iMaterial, materials, rAlbR, rAlbG, rAlbB, n);
  uint32_t* __restrict emitters = sc_.emitters.data();
  size_t n_emitters = 0;
  if (ctx_.any_emissive)
    for (size_t s = begin_[kDiffuse]; s < m; ++s)
      if (materials[iMaterial[s]].emissive()) emitters[n_emitters++] = uint32_t(s);
  emitters_ = n_emitters;
  gather_corners(begin_[kDiffuse], m);
  samplers(m);
  lobes(begin_[kMicrofacet], begin_[kMirror]);
  delta_lobes(begin_[kMirror], begin_[kEmitterOnly]);
}

/// The microfacet range's lobes into their rows (g++ gathers no fields of the materials).
void ShadeBatch::lobes(size_t b, size_t e) {
  PT_ROWS
  for (size_t s = b; s < e; ++s) {
    const MicrofacetLobe& lobe = material(s).lobe;
    rMfAlpha[s] = lobe.alpha;
    store3(rMfEtaR, rMfEtaG, rMfEtaB, s, lobe.eta);
    store3(rMfKR, rMfKG, rMfKB, s, lobe.k);
  }
}

/// The mirror, glass and refraction ranges' reflectance, transmittance and ior into their rows.
void ShadeBatch::delta_lobes(size_t b, size_t e) {
  PT_ROWS
  for (size_t s = b; s < e; ++s) {
    const ShadingMaterial& m = material(s);
    store3(rReflR, rReflG, rReflB, s, m.reflectance);
    store3(rTransR, rTransG, rTransB, s, m.transmittance);
    rIor[s] = m.ior;
  }
}

/// PixelSampler::make's fields of each slot, in a loop g++ vectorizes (Sobol) and once for all
/// of a vertex's numbers.
void ShadeBatch::samplers(size_t m) {
  PT_SLOTS
  const uint64_t render_seed = settings_.seed;
  const uint32_t* __restrict pixel = iPixel;
  const uint32_t* __restrict sample = iSample;
  uint32_t* __restrict seed = iSeed;
  uint32_t* __restrict rev = iRevIndex;
  for (size_t s = 0; s < m; ++s) {
    seed[s] = PixelSampler::pixel_seed(render_seed, pixel[s]);
    rev[s] = reverse_bits32(sample[s]);
  }
  if (settings_.sampler == SamplerKind::Random)
    for (size_t s = 0; s < m; ++s) iKey[s] = sample_key(render_seed, pixel[s], sample[s]);
}

/// The hit triangles' corners and vertex normals from their records (StageContext::tri_index,
/// shading_vertices), row by row.
void ShadeBatch::gather_corners(size_t b, size_t e) {
  if (ctx_.vertex_floats() == 6)
    gather_corners_of<true>(b, e);
  else
    gather_corners_of<false>(b, e);
}

template <bool Normals>
void ShadeBatch::gather_corners_of(size_t b, size_t e) {
  PT_SLOTS
  constexpr uint32_t vf = Normals ? 6 : 3;
  // Every row at a constant offset from one base: a store's address is the base, the slot and a
  // displacement. A pointer per row (18 of them) did not fit in registers: g++ parked them in
  // vector registers and moved one out for every store.
  float* __restrict rows = sc_.rows.data();
  auto at = [=](uint32_t r, size_t s) -> float& { return rows[size_t(r) * kRayChunk + s]; };
  const uint8_t* __restrict sphere = iSphere;
  const uint32_t* __restrict prim = iPrim;
  const TriangleIndex* __restrict index = ctx_.tri_index.data();
  const float* __restrict vertices = ctx_.shading_vertices.data();
  for (size_t s = b; s < e; ++s) {
    if (sphere[s]) continue;
    const TriangleIndex& t = index[prim[s]];
#pragma GCC unroll 3
    for (uint32_t c = 0; c < 3; ++c) {
      const float* v = vertices + size_t(t.v[c]) * vf;
      at(kRAx + 3 * c, s) = v[0], at(kRAx + 3 * c + 1, s) = v[1], at(kRAx + 3 * c + 2, s) = v[2];
      if constexpr (Normals) at(kRNax + 3 * c, s) = v[3], at(kRNax + 3 * c + 1, s) = v[4], at(kRNax + 3 * c + 2, s) = v[5];
    }
  }
  if constexpr (!Normals)
    for (uint32_t r = kRNax; r <= kRNcz; ++r) std::fill(row(r) + b, row(r) + e, 0.f);
}

/// The light-list rectangles are not in the BVH: a ray that sees emitters and meets one before
/// its hit (LightSet::hit_area_light, rectangle by rectangle over the chunk) ends there. The
/// tests run over the queue's rows in entry order, so that the slots need no ray origins and hit
/// distances where no sphere needs them.
void ShadeBatch::lights_in_front(const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m) {
  PT_ROWS
  PT_SLOTS
  const float* __restrict ox = rays.ox.data() + i0, * __restrict oy = rays.oy.data() + i0, * __restrict oz = rays.oz.data() + i0;
  const float* __restrict dx = rays.dx.data() + i0, * __restrict dy = rays.dy.data() + i0, * __restrict dz = rays.dz.data() + i0;
  const float* __restrict t_hit = hits.t.data() + i0;
  const uint32_t* __restrict prim = hits.prim.data() + i0;
  // The distance a rectangle must be nearer than: the hit's, or none.
  auto tmax = [=](size_t j) { return prim[j] != kNoHit ? t_hit[j] : kInf; };
  uint8_t* __restrict lit = iLit;  // by entry
  std::fill(lit, lit + m, uint8_t(0));
  uint8_t any = 0;
  for (int idx : lights_.area_rects) {
    const Light L = lights_.lights[size_t(idx)];
#pragma GCC ivdep
    for (size_t j = 0; j < m; ++j) {
      Ray r;
      r.o = Vec3(ox[j], oy[j], oz[j]);
      r.d = Vec3(dx[j], dy[j], dz[j]);
      float t, denom, su, sv;
      const uint8_t hit = area_light_hit(L, r, tmax(j), t, denom, su, sv);
      lit[j] = uint8_t(lit[j] | hit);
      any = uint8_t(any | hit);
    }
  }
  if (!any) return;
  // The few slots whose ray found one and sees emitters: its radiance and MIS weight, one by one.
  for (size_t s = 0; s < m; ++s) {
    const uint32_t j = iEntry[s];
    if (!lit[j] || !iSees[s]) continue;
    iAlive[s] = iCanLight[s] = iCanContinue[s] = 0;
    const int depth = int(iBounce[s]);
    if (!bounce_recorded(settings_, depth)) continue;
    Ray r;
    r.o = Vec3(ox[j], oy[j], oz[j]);
    r.d = Vec3(rDx[s], rDy[s], rDz[s]);
    float t, lpdf = 0.f;
    Vec3 Le(0.f);
    const uint32_t p = iPath[s];
    lights_.hit_area_light(r, tmax(j), t, Le, &lpdf, paths.from_normal(p));
    const float w = iSpecular[s] ? 1.f : power_heuristic(paths.bsdf_pdf[p], n_ * lpdf);
    paths.add_radiance(p, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * Le * w);
  }
}

/// Rays that leave the scene: the environment (the background of camera rays, found by BSDF
/// rays with MIS against its samples) and the ambient light.
void ShadeBatch::misses(PathQueue& paths, size_t e) {
  PT_ROWS
  PT_SLOTS
  const EnvironmentMap* env = lights_.env;
  // Without an environment or an ambient light a miss adds nothing: it ends its path.
  if (!env && !lights_.has_ambient) {
    std::fill(iAlive, iAlive + e, uint8_t(0));
    return;
  }
  // A miss's normal rows hold the shading normal of the vertex its ray left: the environment's
  // product pdf and the ambient light's are that receiver's.
  for (size_t s = 0; s < e; ++s) store3(rNsx, rNsy, rNsz, s, paths.from_normal(iPath[s]));
  if (env && e > 0) env_lookups(*env, e);
  for (size_t s = 0; s < e; ++s) {
    if (!iAlive[s]) continue;
    iAlive[s] = 0;
    const int depth = int(iBounce[s]);
    if (!bounce_recorded(settings_, depth)) continue;
    const bool spec = iSpecular[s] != 0, sees = iSees[s] != 0;
    const Vec3 beta(rBetaR[s], rBetaG[s], rBetaB[s]), rd(rDx[s], rDy[s], rDz[s]);
    const uint32_t p = iPath[s];
    if (env && (depth == 0 || sees)) {
      const float w = (depth == 0 || spec) ? 1.f : power_heuristic(paths.bsdf_pdf[p], n_ * rEnvPdf[s]);
      paths.add_radiance(p, beta * Vec3(rEnvR[s], rEnvG[s], rEnvB[s]) * w);
    }
    if (sees && lights_.has_ambient && rd.y > 0.f) {
      const float w =
          spec ? 1.f : power_heuristic(paths.bsdf_pdf[p], n_ * lights_.ambient_pdf(glm::normalize(rd), Vec3(rNsx[s], rNsy[s], rNsz[s])));
      paths.add_radiance(p, beta * lights_.ambient * w);
    }
  }
}

/// The environment's radiance and pdf for the misses [0, e), over the batch: camera rays see it
/// smooth, later rays by texel (a queue holds one depth; a batch of both takes each its own).
void ShadeBatch::env_lookups(const EnvironmentMap& env, size_t e) {
  PT_ROWS
  PT_SLOTS
#pragma GCC ivdep
  for (size_t s = 0; s < e; ++s) store3(rEnvX, rEnvY, rEnvZ, s, glm::normalize(Vec3(rDx[s], rDy[s], rDz[s])));
  const size_t camera = size_t(std::count(iBounce, iBounce + e, 0u));
  // Later rays by texel with the pdf of their MIS weight; camera rays smooth and without one. In a
  // batch of both, the smooth radiance goes through the BSDF sample's rows (of no use to a miss).
  const bool both = camera > 0 && camera < e;
  if (camera < e) env.lookup(e, false, {rEnvX, rEnvY, rEnvZ, rEnvR, rEnvG, rEnvB, rEnvPdf}, {rNsx, rNsy, rNsz});
  if (camera > 0) env.lookup(e, true, {rEnvX, rEnvY, rEnvZ, both ? rWix : rEnvR, both ? rWiy : rEnvG, both ? rWiz : rEnvB, nullptr});
  for (size_t s = 0; both && s < e; ++s)
    if (iBounce[s] == 0) store3(rEnvR, rEnvG, rEnvB, s, Vec3(rWix[s], rWiy[s], rWiz[s]));
}

/// Surface points, two-sided normals, the shadow rays' origin and (past the diffuse range) wo of
/// slots [b, e) (branch-free; slots that are not alive compute values never read).
void ShadeBatch::surfaces(size_t b, size_t e) {
  const bool smooth = ctx_.scene->tris.has_normals();
  if (ctx_.scene->spheres.size() > 0)
    surfaces_of<true>(b, e, smooth);
  else
    surfaces_of<false>(b, e, smooth);
}

template <bool AnySphere>
void ShadeBatch::surfaces_of(size_t b, size_t e, bool smooth) {
  const float scale = ctx_.scene->offset_scale;
  PT_ROWS
  PT_SLOTS
  const uint8_t* __restrict sphere = iSphere;
  uint8_t* __restrict front_row = iFront;
#pragma GCC ivdep
  for (size_t s = b; s < e; ++s) {
    const Vec3 o(rOx[s], rOy[s], rOz[s]), d(rDx[s], rDy[s], rDz[s]);
    const Vec3 a(rAx[s], rAy[s], rAz[s]), bb(rBx[s], rBy[s], rBz[s]), c(rCx[s], rCy[s], rCz[s]);
    const Vec3 na(rNax[s], rNay[s], rNaz[s]), nb(rNbx[s], rNby[s], rNbz[s]), nc(rNcx[s], rNcy[s], rNcz[s]);
    Vec3 p, ng, ns;
    triangle_surface(a, bb, c, rB1[s], rB2[s], d, smooth, na, nb, nc, p, ng, ns);
    if constexpr (AnySphere) {
      Vec3 sp, sn;
      sphere_surface(a, rRad[s], o, d, rT[s], sp, sn);
      const bool is = sphere[s] != 0;
      p = select3(is, sp, p);
      ng = select3(is, sn, ng);
      ns = select3(is, sn, ns);
    }
    bool front;
    Vec3 g, n;
    two_sided_normals(ng, ns, d, front, g, n);
    const Vec3 so = offset_ray_origin(p, g, scale);
    front_row[s] = front;
    store3(rPx, rPy, rPz, s, p);
    store3(rNgx, rNgy, rNgz, s, g);
    store3(rNsx, rNsy, rNsz, s, n);
    store3(rSox, rSoy, rSoz, s, so);
  }
  // wo for the lobes that read it: every class after the diffuse one (a diffuse BSDF does not).
#pragma GCC ivdep
  for (size_t s = std::max(b, begin_[kMicrofacet]); s < e; ++s) store3(rWox, rWoy, rWoz, s, -glm::normalize(Vec3(rDx[s], rDy[s], rDz[s])));
}

/// What emissive surfaces add: camera rays see either side that emits (and camera-only
/// emitters), later rays a lit side with MIS against the mesh light's samples.
void ShadeBatch::emission(const HitQueue& hits, size_t i0, PathQueue& paths) {
  PT_ROWS
  PT_SLOTS
  for (size_t k = 0; k < emitters_; ++k) {
    const size_t s = sc_.emitters[k];
    const ShadingMaterial& mat = material(s);
    if (!iAlive[s]) continue;
    const int depth = int(iBounce[s]);
    const bool front = iFront[s] != 0, spec = iSpecular[s] != 0;
    const bool lit_side = front || mat.emission_two_sided;
    const bool seen = depth == 0 ? (lit_side || mat.emission_camera_only) : (iSees[s] && lit_side && !mat.emission_camera_only);
    if (!seen || !bounce_recorded(settings_, depth)) continue;
    float w = 1.f;
    if (depth > 0 && !spec && !iSphere[s]) {
      const Vec3 a(rAx[s], rAy[s], rAz[s]), bb(rBx[s], rBy[s], rBz[s]), c(rCx[s], rCy[s], rCz[s]);
      const Vec3 d(rDx[s], rDy[s], rDz[s]), g(rNgx[s], rNgy[s], rNgz[s]);
      const Vec3 ng = select3(front, g, -g);  // the geometric normal by winding
      const float area = 0.5f * glm::length(glm::cross(bb - a, c - a));
      const float len = glm::length(d);
      const float t = hits.t[i0 + iEntry[s]];
      const float lpdf = lights_.mesh_light_pdf(iPrim[s], area, t * len, -glm::dot(ng, d) / len);
      // An emitter next-event estimation never samples has lpdf 0: the weight is then 1.
      w = power_heuristic(paths.bsdf_pdf[iPath[s]], n_ * lpdf);
    }
    paths.add_radiance(iPath[s], Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * mat.emission * w);
  }
}

/// The BSDF samples of the hits that trace a BSDF ray, class by class.
void ShadeBatch::bsdf_samples() {
  PT_ROWS
  PT_SLOTS
  const size_t b = begin_[kDiffuse], e = begin_[kEmitterOnly];
  draw2(kSlotBsdf0, b, e, rU, rV);
  // The third number chooses reflection or refraction of glass; no other BSDF draws it.
  draw1(kSlotBsdf2, begin_[kGlass], begin_[kGlass + 1], rU3);
  uint8_t* __restrict valid = iBsValid;
  uint8_t* __restrict delta = iBsDelta;
  auto store = [=](size_t s, const BsdfSample& bs) {
    store3(rWix, rWiy, rWiz, s, bs.wi);
    store3(rWtR, rWtG, rWtB, s, bs.weight);
    rBsPdf[s] = bs.pdf;
    valid[s] = bs.valid;
    delta[s] = bs.delta;
  };
  const size_t de = begin_[kDiffuse + 1];
  if (ctx_.guide.q > 0.f) {
    // Aimed at the specular spheres or by the cosine, by a third number (render/guiding.hpp).
    draw1(kSlotBsdf2, b, de, rU3);
    const GuideTargets guide = ctx_.guide;
#pragma GCC ivdep
    for (size_t s = b; s < de; ++s) {
      const Vec3 ns(rNsx[s], rNsy[s], rNsz[s]);
      store(s, guided_diffuse_sample(guide_cones(guide, Vec3(rPx[s], rPy[s], rPz[s]), ns), Vec3(rAlbR[s], rAlbG[s], rAlbB[s]), ns, rU[s],
                                     rV[s], rU3[s]));
    }
  } else
#pragma GCC ivdep
    for (size_t s = b; s < de; ++s)
      store(s, diffuse_sample(Vec3(rAlbR[s], rAlbG[s], rAlbB[s]), sample_cosine_hemisphere(rU[s], rV[s]), Vec3(rNsx[s], rNsy[s], rNsz[s])));
  microfacet_samples(de, begin_[kMirror], store);
  delta_samples(store);
}

/// The mirror, glass and refraction ranges' samples, a loop per kind over its rows (each
/// vectorizes). Slots that do not continue compute samples never read.
template <class Store>
void ShadeBatch::delta_samples(Store store) {
  PT_ROWS
  PT_SLOTS
  const uint8_t* __restrict front = iFront;
  const size_t mb = begin_[kMirror], me = begin_[kGlass];
#pragma GCC ivdep
  for (size_t s = mb; s < me; ++s)
    store(s, mirror_sample(Vec3(rReflR[s], rReflG[s], rReflB[s]), Vec3(rWox[s], rWoy[s], rWoz[s]), Vec3(rNsx[s], rNsy[s], rNsz[s])));
  auto dielectric = [&](auto glass, size_t b, size_t e) {
#pragma GCC ivdep
    for (size_t s = b; s < e; ++s)
      store(s, dielectric_sample<decltype(glass)::value>(Vec3(rReflR[s], rReflG[s], rReflB[s]), Vec3(rTransR[s], rTransG[s], rTransB[s]),
                                                         rIor[s], Vec3(rWox[s], rWoy[s], rWoz[s]), Vec3(rNsx[s], rNsy[s], rNsz[s]),
                                                         front[s] != 0, rU3[s]));
  };
  dielectric(std::true_type{}, begin_[kGlass], begin_[kRefraction]);
  dielectric(std::false_type{}, begin_[kRefraction], begin_[kEmitterOnly]);
}

/// The microfacet slots' BSDF samples [b, e), lanes at a time: the local views, the normals
/// (visible_slopes steps a block of lanes together), the samples from them. Each loop vectorizes.
template <class Store>
void ShadeBatch::microfacet_samples(size_t b, size_t e, Store store) {
  constexpr size_t kL = MicrofacetLobe::kLanes;
  const MicrofacetSampling mode = settings_.microfacet_sampling;
  PT_ROWS
  auto lobe_at = [=](size_t s) {
    return MicrofacetLobe{rMfAlpha[s], Vec3(rMfEtaR[s], rMfEtaG[s], rMfEtaB[s]), Vec3(rMfKR[s], rMfKG[s], rMfKB[s]), mode};
  };
  auto wo_at = [=](size_t s) { return to_local(Vec3(rWox[s], rWoy[s], rWoz[s]), Vec3(rNsx[s], rNsy[s], rNsz[s])); };
  for (size_t s0 = b; s0 < e; s0 += kL) {
    const size_t m = std::min(kL, e - s0);
    float ox[kL], oy[kL], oz[kL], nx[kL], ny[kL], nz[kL];  // the local views, the normals
    for (size_t l = 0; l < m; ++l) {
      const Vec3 wo = wo_at(s0 + l);
      ox[l] = wo.x, oy[l] = wo.y, oz[l] = wo.z;
    }
    if (mode == MicrofacetSampling::Visible) {
      float wx[kL], wy[kL], wz[kL], sx[kL], sy[kL];  // the stretched views, their slopes
      for (size_t l = 0; l < m; ++l) {
        const Vec3 ws = lobe_at(s0 + l).stretched(Vec3(ox[l], oy[l], oz[l]));
        wx[l] = ws.x, wy[l] = ws.y, wz[l] = ws.z;
      }
      MicrofacetLobe::visible_slopes(m, wz, rU + s0, rV + s0, sx, sy);
      for (size_t l = 0; l < m; ++l) {
        const Vec3 n = lobe_at(s0 + l).visible_normal(Vec3(wx[l], wy[l], wz[l]), sx[l], sy[l]);
        nx[l] = n.x, ny[l] = n.y, nz[l] = n.z;
      }
    } else
      for (size_t l = 0; l < m; ++l) {
        const Vec3 n = lobe_at(s0 + l).walter_normal(rU[s0 + l], rV[s0 + l]);
        nx[l] = n.x, ny[l] = n.y, nz[l] = n.z;
      }
#pragma GCC ivdep
    for (size_t l = 0; l < m; ++l) {
      const size_t s = s0 + l;
      const MicrofacetLobe lobe = lobe_at(s);
      const Vec3 ns(rNsx[s], rNsy[s], rNsz[s]);
      BsdfSample bs;
      bs.valid = lobe.from_normal(Vec3(ox[l], oy[l], oz[l]), Vec3(nx[l], ny[l], nz[l]), bs.wi, bs.weight, bs.pdf);
      bs.wi = to_world(bs.wi, ns);
      store(s, bs);
    }
  }
}

/// The continuation rays of slots [b, e) (bsdf_continuation, branch-free over the batch).
void ShadeBatch::continuations(size_t b, size_t e) {
  const float scale = ctx_.scene->offset_scale;
  PT_ROWS
  PT_SLOTS
  const uint8_t* __restrict cont = iCanContinue;
  const uint8_t* __restrict valid = iBsValid;
  const uint8_t* __restrict delta = iBsDelta;
  uint8_t* __restrict ok = iNextOk;
#pragma GCC ivdep
  for (size_t s = b; s < e; ++s) {
    BsdfSample bs;
    bs.wi = Vec3(rWix[s], rWiy[s], rWiz[s]);
    bs.weight = Vec3(rWtR[s], rWtG[s], rWtB[s]);
    bs.pdf = rBsPdf[s];
    bs.valid = valid[s] != 0;
    bs.delta = delta[s] != 0;
    const Continuation c = bsdf_continuation(bs, Vec3(rPx[s], rPy[s], rPz[s]), Vec3(rNgx[s], rNgy[s], rNgz[s]),
                                             Vec3(rNsx[s], rNsy[s], rNsz[s]), Vec3(rBetaR[s], rBetaG[s], rBetaB[s]), scale);
    ok[s] = uint8_t((cont[s] != 0) & c.ok);
    store3(rNox, rNoy, rNoz, s, c.ray.o);
    store3(rNbR, rNbG, rNbB, s, c.beta);
    rNpdf[s] = c.pdf;
  }
}

/// The continuations: each path advanced, its ray queued.
void ShadeBatch::push_continuations(PathQueue& paths, size_t m, RayQueue& q) {
  PT_ROWS
  PT_SLOTS
  q.ensure_room(m);
  size_t n = q.count;
  float *ox = q.ox.data(), *oy = q.oy.data(), *oz = q.oz.data(), *dx = q.dx.data(), *dy = q.dy.data(), *dz = q.dz.data();
  float* tmax = q.tmax.data();
  uint32_t* path = q.path.data();
  const size_t b = begin_[kDiffuse], e = begin_[kEmitterOnly];
  // In slot order: the next stages take each ray on its own, so a queue's order changes no
  // path's sums.
  for (size_t s = b; s < e; ++s) {
    if (!iNextOk[s]) continue;
    const uint32_t p = iPath[s];
    paths.advance(p, iBounce[s], Vec3(rNbR[s], rNbG[s], rNbB[s]), rNpdf[s], iBsDelta[s] != 0, Vec3(rNsx[s], rNsy[s], rNsz[s]));
    ox[n] = rNox[s];
    oy[n] = rNoy[s];
    oz[n] = rNoz[s];
    dx[n] = rWix[s];
    dy[n] = rWiy[s];
    dz[n] = rWiz[s];
    tmax[n] = kInf;
    path[n] = p;
    ++n;
  }
  q.count = n;
}

void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths, RayQueue& next,
                 ShadowQueue& shadows) {
  next.clear();
  shadows.clear();
  const size_t n = rays.size();
  for (size_t i0 = 0; i0 < n; i0 += kRayChunk) shade_chunk(ctx, rays, hits, paths, i0, std::min(kRayChunk, n - i0), next, shadows);
}

void shade_chunk(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m, RayQueue& next,
                 ShadowQueue& shadows) {
  thread_local ShadeScratch scratch;
  ShadeBatch batch(ctx, scratch);
  batch.shade(rays, hits, paths, i0, m, next, shadows);
}

}  // namespace pt

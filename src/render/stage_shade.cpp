// shade: every vertex of a chunk in SoA batches. The chunk's entries are sorted by what shades them
// (a miss, or the hit material's BSDF kind) into dense ranges of slots, as pbrt-v4's wavefront
// keeps one queue per material; each step below is a loop over a range. Both integrators run it:
// the wavefront over its queues, the per-path loop over a batch of one path.
#include "render/shade_batch.hpp"

#include <algorithm>

namespace pt {

namespace {

/// One chunk of the shade stage's queues, shaded class by class.
class ShadeBatch {
 public:
  ShadeBatch(const StageContext& ctx, ShadeScratch& sc)
      : ctx_(ctx),
        settings_(*ctx.settings),
        lights_(*ctx.lights),
        sc_(sc),
        pairs_(ctx.light_pairs),
        samples_(settings_.hemisphere ? size_t(ctx.probe_count) : ctx.light_pairs.size()),
        n_(float(lights_.samples_per_light)) {}

  void shade(const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m, RayQueue& next, ShadowQueue& shadows) {
    classify(hits, i0, m);
    gather(rays, hits, paths, i0, m);
    if (!lights_.area_rects.empty()) lights_in_front(paths, m);
    misses(paths, begin_[kDiffuse]);
    const size_t hb = begin_[kDiffuse];
    if (hb == m) return;
    surfaces(hb, m);
    emission(paths);
    bsdf_samples();
    continuations(hb, begin_[kEmitterOnly]);
    if (ctx_.direct_enabled && begin_[kDiffuse] < begin_[kMirror])
      for (size_t k0 = 0; k0 < samples_; k0 += kLightBlock) {
        const size_t k1 = std::min(samples_, k0 + kLightBlock);
        light_block(k0, k1);
        push_shadows(k1 - k0, m, shadows);
      }
    push_continuations(paths, m, next);
  }

 private:
  const StageContext& ctx_;
  const RenderSettings& settings_;
  const LightSet& lights_;
  ShadeScratch& sc_;
  const std::vector<LightPair>& pairs_;
  const size_t samples_;  ///< light samples (or -H probes) per vertex
  const float n_;         ///< samples per light: what a BSDF ray's MIS weighs the light's pdf by
  size_t begin_[kClasses + 1] = {};
  size_t emitters_ = 0;  ///< sc_.emitters[0, emitters_): the hits on emissive surfaces

  float* row(uint32_t r) { return sc_.rows.data() + size_t(r) * kRayChunk; }
  float* lrow(size_t k, uint32_t r) { return sc_.light_rows.data() + (k * kLRows + r) * kRayChunk; }
  /// The output rows of block sample kb: the shadow ray's direction and tmax, the contribution,
  /// and whether it is queued.
  struct BlockRows {
    float *dx, *dy, *dz, *tmax, *cr, *cg, *cb;
    uint8_t* ok;
    PT_FORCEINLINE void store(size_t s, bool keep, const Vec3& d, float t, const Vec3& c) const {
      ok[s] = uint8_t(keep);
      store3(dx, dy, dz, s, d);
      tmax[s] = t;
      store3(cr, cg, cb, s, c);
    }
  };
  BlockRows block_rows(size_t kb) {
    return {lrow(kb, kLDx), lrow(kb, kLDy), lrow(kb, kLDz), lrow(kb, kLTmax),
            lrow(kb, kLCr), lrow(kb, kLCg), lrow(kb, kLCb), sc_.light_ok.data() + kb * kRayChunk};
  }
  const ShadingMaterial& material(size_t s) const { return ctx_.materials[sc_.Material[s]]; }
  PixelSampler sampler(size_t s) const { return PixelSampler{sc_.Key[s], sc_.Seed[s], sc_.RevIndex[s], settings_.sampler}; }

  /// Slots by class: a counting sort of the chunk's entries (stable, so a class keeps queue order).
  void classify(const HitQueue& hits, size_t i0, size_t m) {
    PT_SLOTS
    const Scene& scene = *ctx_.scene;
    // The rows as local pointers: the byte stores would otherwise reload every vector's data.
    const uint32_t* __restrict prims = hits.prim.data() + i0;
    const uint32_t* __restrict tri_material = scene.tris.material.data();
    const uint32_t* __restrict sphere_material = scene.spheres.material.data();
    const ShadingMaterial* __restrict materials = ctx_.materials.data();
    uint32_t* __restrict entry_material = sc_.entry_material.data();
    uint8_t* __restrict cls = sc_.cls.data();
    size_t count[kClasses] = {};
    for (size_t j = 0; j < m; ++j) {
      const uint32_t prim = prims[j];
      ShadeClass c = kMiss;
      if (prim != kNoHit) {
        const PrimId id{prim};
        const uint32_t mat = id.is_sphere() ? sphere_material[id.index()] : tri_material[prim];
        c = shade_class(materials[mat].kind);
        entry_material[j] = mat;
      }
      cls[j] = c;
      ++count[c];
    }
    begin_[0] = 0;
    for (size_t c = 0; c < kClasses; ++c) begin_[c + 1] = begin_[c] + count[c];
    size_t next[kClasses];
    std::copy(begin_, begin_ + kClasses, next);
    for (size_t j = 0; j < m; ++j) {
      const size_t s = next[sc_.cls[j]]++;
      sc_.slot_of[j] = uint32_t(s);
      iEntry[s] = uint32_t(j);
    }
  }

  /// Rays, hits, path state and primitives into the slots (scalar loads).
  void gather(const RayQueue& rays, const HitQueue& hits, const PathQueue& paths, size_t i0, size_t m) {
    const Scene& scene = *ctx_.scene;
    const TriangleSoA& tris = scene.tris;
    const SphereSoA& spheres = scene.spheres;
    PT_ROWS
    PT_SLOTS
    const size_t hits_begin = begin_[kDiffuse], lights_end = begin_[kMirror], delta_end = begin_[kEmitterOnly];
    DepthRules rules;
    // The queues' and the scene's rows as local pointers, the emitter count in a local: the byte
    // stores would otherwise reload every vector's data and the count.
    const float* __restrict ox = rays.ox.data(), * __restrict oy = rays.oy.data(), * __restrict oz = rays.oz.data();
    const float* __restrict dx = rays.dx.data(), * __restrict dy = rays.dy.data(), * __restrict dz = rays.dz.data();
    const uint32_t* __restrict ray_path = rays.path.data();
    const float* __restrict hit_t = hits.t.data(), * __restrict hit_b1 = hits.b1.data(), * __restrict hit_b2 = hits.b2.data();
    const uint32_t* __restrict hit_prim = hits.prim.data();
    const float* __restrict beta_r = paths.beta_r.data(), * __restrict beta_g = paths.beta_g.data(), * __restrict beta_b = paths.beta_b.data();
    const uint32_t* __restrict pixel = paths.pixel.data(), * __restrict sample = paths.sample.data();
    const uint16_t* __restrict path_depth = paths.depth.data();
    const uint8_t* __restrict path_specular = paths.specular.data();
    const uint32_t* __restrict ti0 = tris.i0.data(), * __restrict ti1 = tris.i1.data(), * __restrict ti2 = tris.i2.data();
    const uint32_t* __restrict entry_material = sc_.entry_material.data();
    const ShadingMaterial* __restrict materials = ctx_.materials.data();
    uint32_t* __restrict emitters = sc_.emitters.data();
    size_t n_emitters = 0;
    for (size_t s = 0; s < m; ++s) {
      const size_t i = i0 + iEntry[s];
      const uint32_t p = ray_path[i];
      iPath[s] = p;
      rOx[s] = ox[i];
      rOy[s] = oy[i];
      rOz[s] = oz[i];
      rDx[s] = dx[i];
      rDy[s] = dy[i];
      rDz[s] = dz[i];
      rT[s] = hit_t[i];
      rB1[s] = hit_b1[i];
      rB2[s] = hit_b2[i];
      rBetaR[s] = beta_r[p];
      rBetaG[s] = beta_g[p];
      rBetaB[s] = beta_b[p];
      iPixel[s] = pixel[p];
      iSample[s] = sample[p];
      const int depth = path_depth[p];
      iBounce[s] = uint32_t(depth);
      if (depth != rules.depth) rules = DepthRules(ctx_, depth);
      const bool spec = path_specular[p] != 0;
      iSpecular[s] = spec;
      iSees[s] = spec ? rules.sees_specular : rules.sees_diffuse;
      iAlive[s] = 1;
      // Whether the hit takes light samples (a diffuse or microfacet lobe) and traces a BSDF ray
      // (mirror, glass and refraction being delta lobes); misses do neither.
      const bool hit = s >= hits_begin;
      iCanLight[s] = hit & (s < lights_end) & rules.light;
      iCanContinue[s] = hit & (s < delta_end) & (s >= lights_end ? rules.continue_delta : rules.continue_diffuse);
      const uint32_t prim = hit_prim[i];
      iPrim[s] = prim;
      const bool sphere = prim != kNoHit && PrimId{prim}.is_sphere();
      iSphere[s] = sphere;
      iVi0[s] = iVi1[s] = iVi2[s] = 0;
      uint32_t mat = 0;
      if (sphere) {
        const uint32_t k = PrimId{prim}.index();
        mat = entry_material[iEntry[s]];
        rAx[s] = spheres.cx[k];
        rAy[s] = spheres.cy[k];
        rAz[s] = spheres.cz[k];
        rRad[s] = spheres.r[k];
      } else if (prim != kNoHit) {
        mat = entry_material[iEntry[s]];
        iVi0[s] = ti0[prim];
        iVi1[s] = ti1[prim];
        iVi2[s] = ti2[prim];
      }
      iMaterial[s] = mat;
      const ShadingMaterial& M = materials[mat];
      store3(rAlbR, rAlbG, rAlbB, s, M.albedo);
      if (prim != kNoHit && M.emissive()) emitters[n_emitters++] = uint32_t(s);
    }
    emitters_ = n_emitters;
    gather_corners(begin_[kDiffuse], m);
    samplers(m);
    lobes(begin_[kMicrofacet], begin_[kMirror]);
  }

  /// The microfacet range's lobes into their rows (g++ gathers no fields of the materials).
  void lobes(size_t b, size_t e) {
    PT_ROWS
    for (size_t s = b; s < e; ++s) {
      const MicrofacetLobe& lobe = material(s).lobe;
      rMfAlpha[s] = lobe.alpha;
      store3(rMfEtaR, rMfEtaG, rMfEtaB, s, lobe.eta);
      store3(rMfKR, rMfKG, rMfKB, s, lobe.k);
    }
  }

  /// PixelSampler::make's fields of each slot, in a loop g++ vectorizes (Sobol) and once for all
  /// of a vertex's numbers.
  void samplers(size_t m) {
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

  /// The hit triangles' corners and vertex normals, in loops of their own: their loads do not wait
  /// on one another, so their cache misses overlap.
  void gather_corners(size_t b, size_t e) {
    PT_SLOTS
    const TriangleSoA& tris = ctx_.scene->tris;
    float* R[kFloatRows];
    for (uint32_t r = 0; r < kFloatRows; ++r) R[r] = row(r);
    const uint32_t* vi[3] = {iVi0, iVi1, iVi2};
    const uint8_t* __restrict sphere = iSphere;
    for (size_t s = b; s < e; ++s) {
      if (sphere[s]) continue;
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = vi[c][s];
        R[kRAx + 3 * c][s] = tris.px[v];
        R[kRAy + 3 * c][s] = tris.py[v];
        R[kRAz + 3 * c][s] = tris.pz[v];
      }
    }
    if (tris.has_normals())
      for (size_t s = b; s < e; ++s) {
        if (sphere[s]) continue;
        for (int c = 0; c < 3; ++c) {
          const uint32_t v = vi[c][s];
          R[kRNax + 3 * c][s] = tris.nx[v];
          R[kRNay + 3 * c][s] = tris.ny[v];
          R[kRNaz + 3 * c][s] = tris.nz[v];
        }
      }
    else
      for (uint32_t r = kRNax; r <= kRNcz; ++r) std::fill(R[r] + b, R[r] + e, 0.f);
  }

  /// The light-list rectangles are not in the BVH: a ray that sees emitters and meets one before
  /// its hit (LightSet::hit_area_light, rectangle by rectangle over the batch) ends there.
  void lights_in_front(PathQueue& paths, size_t m) {
    PT_ROWS
    PT_SLOTS
    uint8_t* __restrict lit = iLit;
    const uint8_t* __restrict sees = iSees;
    for (size_t s = 0; s < m; ++s) {
      rLt[s] = iPrim[s] != kNoHit ? rT[s] : kInf;
      lit[s] = 0;
    }
    for (int idx : lights_.area_rects) {
      const Light L = lights_.lights[size_t(idx)];
#pragma GCC ivdep
      for (size_t s = 0; s < m; ++s) {
        Ray r;
        r.o = Vec3(rOx[s], rOy[s], rOz[s]);
        r.d = Vec3(rDx[s], rDy[s], rDz[s]);
        float t, denom, su, sv;
        const bool hit = area_light_hit(L, r, rLt[s], t, denom, su, sv);
        lit[s] = uint8_t(lit[s] | (hit & (sees[s] != 0)));
      }
    }
    // The few rays that found one: its radiance and MIS weight, one by one.
    for (size_t s = 0; s < m; ++s) {
      if (!lit[s]) continue;
      iAlive[s] = iCanLight[s] = iCanContinue[s] = 0;
      const int depth = int(iBounce[s]);
      if (!bounce_recorded(settings_, depth)) continue;
      Ray r;
      r.o = Vec3(rOx[s], rOy[s], rOz[s]);
      r.d = Vec3(rDx[s], rDy[s], rDz[s]);
      float t, lpdf = 0.f;
      Vec3 Le(0.f);
      const uint32_t p = iPath[s];
      lights_.hit_area_light(r, rLt[s], t, Le, &lpdf, paths.from_normal(p));
      const float w = iSpecular[s] ? 1.f : power_heuristic(paths.bsdf_pdf[p], n_ * lpdf);
      paths.add_radiance(p, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * Le * w);
    }
  }

  /// Rays that leave the scene: the environment (the background of camera rays, found by BSDF
  /// rays with MIS against its samples) and the ambient light.
  void misses(PathQueue& paths, size_t e) {
    PT_ROWS
    PT_SLOTS
    const EnvironmentMap* env = lights_.env;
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
        const float w = spec ? 1.f : power_heuristic(paths.bsdf_pdf[p], n_ * lights_.ambient_pdf(glm::normalize(rd)));
        paths.add_radiance(p, beta * lights_.ambient * w);
      }
    }
  }

  /// The environment's radiance and pdf for the misses [0, e), over the batch: camera rays see it
  /// smooth, later rays by texel (a queue holds one depth; a batch of both takes each its own).
  void env_lookups(const EnvironmentMap& env, size_t e) {
    PT_ROWS
    PT_SLOTS
#pragma GCC ivdep
    for (size_t s = 0; s < e; ++s) store3(rEnvX, rEnvY, rEnvZ, s, glm::normalize(Vec3(rDx[s], rDy[s], rDz[s])));
    const size_t camera = size_t(std::count(iBounce, iBounce + e, 0u));
    const EnvironmentMap::Rows io{rEnvX, rEnvY, rEnvZ, rEnvR, rEnvG, rEnvB, rEnvPdf};
    const bool both = camera > 0 && camera < e;  // then the smooth radiance goes through the BSDF
    if (camera < e) env.lookup(e, false, io);    // sample's rows, of no use to a miss
    if (camera > 0) env.lookup(e, true, both ? EnvironmentMap::Rows{rEnvX, rEnvY, rEnvZ, rWix, rWiy, rWiz, nullptr} : io);
    for (size_t s = 0; both && s < e; ++s)
      if (iBounce[s] == 0) store3(rEnvR, rEnvG, rEnvB, s, Vec3(rWix[s], rWiy[s], rWiz[s]));
  }

  /// Surface points, two-sided normals, wo and the shadow rays' origin of slots [b, e)
  /// (branch-free; slots that are not alive compute values never read).
  void surfaces(size_t b, size_t e) {
    const bool smooth = ctx_.scene->tris.has_normals();
    if (ctx_.scene->spheres.size() > 0)
      surfaces_of<true>(b, e, smooth);
    else
      surfaces_of<false>(b, e, smooth);
  }
  template <bool AnySphere>
  void surfaces_of(size_t b, size_t e, bool smooth) {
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
      const Vec3 wo = -glm::normalize(d);
      const Vec3 so = offset_ray_origin(p, g, scale);
      front_row[s] = front;
      store3(rPx, rPy, rPz, s, p);
      store3(rNgx, rNgy, rNgz, s, g);
      store3(rNsx, rNsy, rNsz, s, n);
      store3(rWox, rWoy, rWoz, s, wo);
      store3(rSox, rSoy, rSoz, s, so);
    }
  }

  /// What emissive surfaces add: camera rays see either side that emits (and camera-only
  /// emitters), later rays a lit side with MIS against the mesh light's samples.
  void emission(PathQueue& paths) {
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
        const float lpdf = lights_.mesh_light_pdf(iPrim[s], area, rT[s] * len, -glm::dot(ng, d) / len);
        // An emitter next-event estimation never samples has lpdf 0: the weight is then 1.
        w = power_heuristic(paths.bsdf_pdf[iPath[s]], n_ * lpdf);
      }
      paths.add_radiance(iPath[s], Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * mat.emission * w);
    }
  }

  /// PixelSampler::get2(bounce, slot) of slots [b, e) into u, v (Sobol: in vectorized batches).
  void draw2(uint32_t slot, size_t b, size_t e, float* u, float* v) {
    PT_SLOTS
    if (b >= e) return;
    if (settings_.sampler == SamplerKind::Sobol) {
      sobol_get2_many(iSeed + b, iRevIndex + b, iBounce + b, slot, e - b, u + b, v + b);
      return;
    }
    for (size_t s = b; s < e; ++s) sampler(s).get2(iBounce[s], slot, u[s], v[s]);
  }
  void draw1(uint32_t slot, size_t b, size_t e, float* u) {
    for (size_t s = b; s < e; ++s) u[s] = sampler(s).get1(sc_.Bounce[s], slot);
  }

  /// The BSDF samples of the hits that trace a BSDF ray, class by class.
  void bsdf_samples() {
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
#pragma GCC ivdep
    for (size_t s = b; s < de; ++s)
      store(s, diffuse_sample(Vec3(rAlbR[s], rAlbG[s], rAlbB[s]), sample_cosine_hemisphere(rU[s], rV[s]), Vec3(rNsx[s], rNsy[s], rNsz[s])));
    for (size_t s = de; s < e; ++s) {
      if (!iCanContinue[s]) continue;
      const Vec3 wo(rWox[s], rWoy[s], rWoz[s]), ns(rNsx[s], rNsy[s], rNsz[s]);
      store(s, sample_bsdf(material(s), wo, ns, iFront[s] != 0, rU[s], rV[s], rU3[s]));
    }
  }

  /// The continuation rays of slots [b, e) (bsdf_continuation, branch-free over the batch).
  void continuations(size_t b, size_t e) {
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

  /// Light samples [k0, k1) of every light-sampling slot (or -H probes), into the block's rows.
  void light_block(size_t k0, size_t k1) {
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
  void area_weights(const Light& L, size_t b, size_t e) {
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
  void light_sample(const LightUnit& u, size_t kb, size_t b, size_t e) {
    const float scale = ctx_.scene->offset_scale;
    const float* __restrict u1 = lrow(kb, kLU1);
    const float* __restrict u2 = lrow(kb, kLU2);
    const float* __restrict u3 = lrow(kb, kLU3);
    PT_ROWS
    PT_SLOTS
    auto each = [&](auto sample) { shadows_of(u.samples, kb, b, e, sample); };
    if (u.kind == LightUnit::Kind::environment) {
      // The map's samples over the batch, then each slot's LightSample from the rows.
      lights_.env->sample(e - b, u1 + b, u2 + b, {rEnvX + b, rEnvY + b, rEnvZ + b, rEnvR + b, rEnvG + b, rEnvB + b, rEnvPdf + b},
                          iEnvOk + b);
      const uint8_t* __restrict env_ok = iEnvOk;
      each([=](size_t s, const Vec3&, const Vec3&) {
        return environment_light_sample(env_ok[s] != 0, Vec3(rEnvX[s], rEnvY[s], rEnvZ[s]), Vec3(rEnvR[s], rEnvG[s], rEnvB[s]), rEnvPdf[s]);
      });
      return;
    }
    if (u.kind != LightUnit::Kind::list) {
      const Scene& scene = *ctx_.scene;
      const LightSet* lights = &lights_;
      const LightUnit unit = u;
      each([=, &scene](size_t s, const Vec3& p, const Vec3& n) { return lights->sample(scene, unit, p, n, u1[s], u2[s], u3[s]); });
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
      case LightKind::Ambient: each([=](size_t s, const Vec3&, const Vec3&) { return ambient_light_sample(L, u1[s], u2[s]); }); break;
      case LightKind::Triangle: break;  // never a light-list unit: emissive triangles are the mesh light
    }
  }

  /// light_sample_shadow of each slot's light sample (sample(s, p, ns)) into the block's rows:
  /// the diffuse range with f = albedo / pi (vectorized), the microfacet range with eval_bsdf.
  template <class SampleFn>
  void shadows_of(int samples, size_t kb, size_t b, size_t e, SampleFn&& sample) {
    const bool mis = mis_enabled(settings_);
    PT_ROWS
    PT_SLOTS
    const BlockRows out = block_rows(kb);
    const uint8_t* __restrict can_light = iCanLight;
    const uint8_t* __restrict cont = iCanContinue;
    auto store = [=](size_t s, const LightShadow& sh) { out.store(s, (can_light[s] != 0) & sh.ok, sh.ray.d, sh.ray.tmax, sh.contrib); };
    const size_t md = std::min(e, begin_[kMicrofacet]);
    // The rows are distinct arrays of one scratch; g++ cannot prove it.
#pragma GCC ivdep
    for (size_t s = b; s < md; ++s) {
      const Vec3 p(rPx[s], rPy[s], rPz[s]), ng(rNgx[s], rNgy[s], rNgz[s]), ns(rNsx[s], rNsy[s], rNsz[s]);
      const LightShadow sh =
          light_sample_shadow(sample(s, p, ns), Vec3(rSox[s], rSoy[s], rSoz[s]), ng, ns, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]),
                              diffuse_f(Vec3(rAlbR[s], rAlbG[s], rAlbB[s])), samples, mis & (cont[s] != 0));
      store(s, sh);
    }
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
  void probes(size_t kb, size_t b, size_t e) {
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
      out.store(s, ok, wi, kInf, Vec3(rBetaR[s], rBetaG[s], rBetaB[s]) * f * (l.z / kUniformHemispherePdf * inv_n));
    }
  }

  /// The block's shadow rays, entry by entry in queue order, each entry's in sample order.
  void push_shadows(size_t nk, size_t m, ShadowQueue& q) {
    PT_ROWS
    PT_SLOTS
    q.ensure_room(m * nk);
    size_t n = q.count;
    float *ox = q.ox.data(), *oy = q.oy.data(), *oz = q.oz.data(), *dx = q.dx.data(), *dy = q.dy.data(), *dz = q.dz.data();
    float *tmax = q.tmax.data(), *cr = q.cr.data(), *cg = q.cg.data(), *cb = q.cb.data();
    uint32_t* path = q.path.data();
    // Branch-free appends (every entry written, the count advanced by whether it is kept): which
    // light samples pass is not predictable.
    for (size_t j = 0; j < m; ++j) {
      const size_t s = sc_.slot_of[j];
      if (!iCanLight[s]) continue;
      for (size_t kb = 0; kb < nk; ++kb) {
        const float* l = sc_.light_rows.data() + kb * kLRows * kRayChunk + s;
        ox[n] = rSox[s];
        oy[n] = rSoy[s];
        oz[n] = rSoz[s];
        dx[n] = l[kLDx * kRayChunk];
        dy[n] = l[kLDy * kRayChunk];
        dz[n] = l[kLDz * kRayChunk];
        tmax[n] = l[kLTmax * kRayChunk];
        cr[n] = l[kLCr * kRayChunk];
        cg[n] = l[kLCg * kRayChunk];
        cb[n] = l[kLCb * kRayChunk];
        path[n] = iPath[s];
        n += sc_.light_ok[kb * kRayChunk + s];
      }
    }
    q.count = n;
  }

  /// The continuations in queue order: each path advanced, its ray queued.
  void push_continuations(PathQueue& paths, size_t m, RayQueue& q) {
    PT_ROWS
    PT_SLOTS
    q.ensure_room(m);
    size_t n = q.count;
    float *ox = q.ox.data(), *oy = q.oy.data(), *oz = q.oz.data(), *dx = q.dx.data(), *dy = q.dy.data(), *dz = q.dz.data();
    float* tmax = q.tmax.data();
    uint32_t* path = q.path.data();
    const size_t b = begin_[kDiffuse], e = begin_[kEmitterOnly];
    for (size_t j = 0; j < m; ++j) {
      const size_t s = sc_.slot_of[j];
      if (s < b || s >= e || !iNextOk[s]) continue;
      const uint32_t p = iPath[s];
      paths.advance(p, Vec3(rNbR[s], rNbG[s], rNbB[s]), rNpdf[s], iBsDelta[s] != 0, Vec3(rNsx[s], rNsy[s], rNsz[s]));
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
};

}  // namespace

void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths, RayQueue& next,
                 ShadowQueue& shadows) {
  next.clear();
  shadows.clear();
  thread_local ShadeScratch scratch;
  ShadeBatch batch(ctx, scratch);
  const size_t n = rays.size();
  for (size_t i0 = 0; i0 < n; i0 += kRayChunk) batch.shade(rays, hits, paths, i0, std::min(kRayChunk, n - i0), next, shadows);
}

}  // namespace pt

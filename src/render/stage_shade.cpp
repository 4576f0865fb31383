#include "render/shade_vertex.hpp"

#include <algorithm>
#include <type_traits>

namespace pt {

namespace {
/// Entries shaded as one batch: their random numbers drawn together (sobol_get2_many), the common
/// vertices (below) computed phase by phase in loops over the batch, the rest one by one.

/// SoA rows of one batch, kRayChunk entries each, declared once (STYLE.md's X-macro lists): the
/// row index kF<name> and, inside FastShade's loops, the row pointer f<name> (PT_ROWS).
#define PT_FAST_ROWS(X) \
  /* gathered */ X(Ox) X(Oy) X(Oz) X(Dx) X(Dy) X(Dz) X(T) X(B1) X(B2) X(BetaR) X(BetaG) X(BetaB) \
  /* triangle corners */ X(Ax) X(Ay) X(Az) X(Bx) X(By) X(Bz) X(Cx) X(Cy) X(Cz) \
  /* their normals */ X(Nax) X(Nay) X(Naz) X(Nbx) X(Nby) X(Nbz) X(Ncx) X(Ncy) X(Ncz) \
  /* sphere radius, albedo */ X(Rad) X(AlbR) X(AlbG) X(AlbB) \
  /* surface point, two-sided normals */ X(Px) X(Py) X(Pz) X(Ngx) X(Ngy) X(Ngz) X(Nsx) X(Nsy) X(Nsz) \
  /* shadow-ray origin */ X(Sox) X(Soy) X(Soz) \
  /* the light's product-sampling corner weights (area_light_weights) */ X(W0) X(W1) X(W2) X(W3) \
  /* continuation */ X(Nox) X(Noy) X(Noz) X(Nwx) X(Nwy) X(Nwz) X(NbR) X(NbG) X(NbB) X(Npdf)
#define PT_ROW_ENUM(name) kF##name,
enum FastRow : uint32_t { PT_FAST_ROWS(PT_ROW_ENUM) kFRows };
#define PT_ROW_POINTER(name) [[maybe_unused]] float* __restrict f##name = row(kF##name);
#define PT_ROWS PT_FAST_ROWS(PT_ROW_POINTER)

/// Rows of light sample k: direction, tmax, contribution.
enum LightRow : uint32_t { kLDx, kLDy, kLDz, kLTmax, kLCr, kLCg, kLCb, kLRows };

struct ShadeScratch {
  std::vector<uint32_t> pixel, sample, bounce;
  std::vector<uint32_t> at;         ///< the chunk's hits: batch entry j is chunk entry at[j]
  std::vector<uint32_t> corner[3];  ///< the hit triangles' vertex indices
  std::vector<float> rows, fast_rows, light_rows;
  /// fast: the batch shades this entry; light_ok / next_ok: what it queues.
  std::vector<uint8_t> fast, light_ok, next_ok, sphere, can_light, can_continue, sees;
  /// The rows of one entry per chunk slot, sized once; reserve sizes those that grow with -l.
  ShadeScratch() {
    for (auto* v : {&pixel, &sample, &bounce, &at, &corner[0], &corner[1], &corner[2]}) v->resize(kRayChunk);
    for (auto* v : {&fast, &next_ok, &sphere, &can_light, &can_continue, &sees}) v->resize(kRayChunk);
    fast_rows.resize(kFRows * kRayChunk);
  }
  void reserve(size_t light_pairs) {
    rows.resize((kRowLight + 2 * light_pairs) * kRayChunk);
    light_rows.resize(kLRows * light_pairs * kRayChunk);
    light_ok.resize(light_pairs * kRayChunk);
  }
};

/// sample_cosine_hemisphere of n pairs, in a loop the compiler vectorizes.
void cosine_directions(const float* __restrict u1, const float* __restrict u2, size_t n, float* __restrict x,
                       float* __restrict y, float* __restrict z) {
  for (size_t i = 0; i < n; ++i) {
    const Vec3 l = sample_cosine_hemisphere(u1[i], u2[i]);
    x[i] = l.x;
    y[i] = l.y;
    z[i] = l.z;
  }
}

/// The vertices the batch shades: a diffuse, non-emissive surface hit by a ray that found no area
/// light in front of it, in a scene whose lights are all light-list lights (area, point,
/// directional, ambient; no emissive triangles), with next-event estimation
/// (not -H). For them the loops below do what shade_vertex does, operation for operation (the same
/// inline functions), so the film is the same bits as the per-path integrator's.
struct FastShade {
  const StageContext& ctx;
  const RenderSettings& S;
  const LightSet& lights;
  ShadeScratch& sc;
  size_t light_pairs;

  float* row(uint32_t r) { return sc.fast_rows.data() + size_t(r) * kRayChunk; }
  float* lrow(size_t k, uint32_t r) { return sc.light_rows.data() + (k * kLRows + r) * kRayChunk; }

  /// Gathers the batch's rays, hits, path state, materials and primitives (scalar loads): entry j
  /// is the queues' i0 + at[j]; marks the entries the batch shades.
  void gather(const RayQueue& rays, const HitQueue& hits, const PathQueue& paths, size_t i0, const uint32_t* at, size_t m) {
    const Scene& scene = *ctx.scene;
    const TriangleSoA& T = scene.tris;
    const SphereSoA& Sp = scene.spheres;
    const bool smooth = T.has_normals();
    PT_ROWS
    float* R[kFRows];
    for (uint32_t r = 0; r < kFRows; ++r) R[r] = row(r);
    uint32_t* __restrict vi[3] = {sc.corner[0].data(), sc.corner[1].data(), sc.corner[2].data()};
    for (size_t j = 0; j < m; ++j) {
      const size_t i = i0 + at[j];
      const uint32_t p = rays.path[i];
      fOx[j] = rays.ox[i]; fOy[j] = rays.oy[i]; fOz[j] = rays.oz[i];
      fDx[j] = rays.dx[i]; fDy[j] = rays.dy[i]; fDz[j] = rays.dz[i];
      fT[j] = hits.t[i]; fB1[j] = hits.b1[i]; fB2[j] = hits.b2[i];
      fBetaR[j] = paths.beta_r[p]; fBetaG[j] = paths.beta_g[p]; fBetaB[j] = paths.beta_b[p];
      const int depth = paths.depth[p];
      sc.can_light[j] = samples_lights(ctx, depth);
      sc.can_continue[j] = continues(S, depth, false);  // the batch shades diffuse surfaces only
      const uint32_t prim = hits.prim[i];
      const bool sphere = prim != kNoHit && PrimId{prim}.is_sphere();
      sc.sphere[j] = sphere;
      bool fast = prim != kNoHit;
      uint32_t mat = 0;
      vi[0][j] = vi[1][j] = vi[2][j] = 0;
      if (sphere) {
        const uint32_t k = PrimId{prim}.index();
        mat = Sp.material[k];
        fAx[j] = Sp.cx[k]; fAy[j] = Sp.cy[k]; fAz[j] = Sp.cz[k];
        fRad[j] = Sp.r[k];
      } else if (fast) {
        mat = T.material[prim];
        vi[0][j] = T.i0[prim]; vi[1][j] = T.i1[prim]; vi[2][j] = T.i2[prim];
      }
      const ShadingMaterial& M = ctx.materials[mat];
      fAlbR[j] = M.albedo.x; fAlbG[j] = M.albedo.y; fAlbB[j] = M.albedo.z;
      fast = fast && M.is_diffuse() && !M.emissive();
      // A ray that also sees emitters may find an area light in front of the surface: shade_vertex's
      // case (tested below for the whole batch).
      sc.sees[j] = sees_emitters(S, depth, paths.specular[p] != 0);
      sc.fast[j] = fast;
    }
    // The corners in a loop of their own: its loads do not wait on one another, so their cache
    // misses overlap (in the loop above they queued behind the index loads).
    const uint8_t* __restrict sphere = sc.sphere.data();
    for (size_t j = 0; j < m; ++j) {
      if (sphere[j]) continue;
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = vi[c][j];
        R[kFAx + 3 * c][j] = T.px[v]; R[kFAy + 3 * c][j] = T.py[v]; R[kFAz + 3 * c][j] = T.pz[v];
      }
    }
    if (smooth)
      for (size_t j = 0; j < m; ++j) {
        if (sphere[j]) continue;
        for (int c = 0; c < 3; ++c) {
          const uint32_t v = vi[c][j];
          R[kFNax + 3 * c][j] = T.nx[v]; R[kFNay + 3 * c][j] = T.ny[v]; R[kFNaz + 3 * c][j] = T.nz[v];
        }
      }
    else
      for (uint32_t r = kFNax; r <= kFNcz; ++r) std::fill(R[r], R[r] + m, 0.f);
    for (int idx : lights.area_rects) front_light_test(lights.lights[size_t(idx)], m);
  }

  /// Clears `fast` for entries that see emitters and whose ray meets area light L before its hit
  /// (area_light_hit, branch-free, over the batch).
  void front_light_test(const Light L, size_t m) {
    PT_ROWS
    const uint8_t* __restrict sees = sc.sees.data();
    uint8_t* __restrict fast = sc.fast.data();
#pragma GCC ivdep
    for (size_t j = 0; j < m; ++j) {
      Ray r;
      r.o = Vec3(fOx[j], fOy[j], fOz[j]);
      r.d = Vec3(fDx[j], fDy[j], fDz[j]);
      r.tmin = 0.f;
      float t, denom, su, sv;
      const bool in_front = area_light_hit(L, r, fT[j], t, denom, su, sv);
      fast[j] = uint8_t((fast[j] != 0) & !((sees[j] != 0) & in_front));
    }
  }

  /// Surface points and two-sided normals of the batch, from the gathered corners (branch-free;
  /// entries that are not shaded here compute garbage that is never read).
  void surfaces(size_t m) {
    const Scene& scene = *ctx.scene;
    const bool smooth = scene.tris.has_normals();
    if (scene.spheres.size() > 0) surfaces_of<true>(m, smooth);
    else surfaces_of<false>(m, smooth);
  }
  template <bool AnySphere>
  void surfaces_of(size_t m, bool smooth) {
    PT_ROWS
    const uint8_t* __restrict sphere = sc.sphere.data();
    for (size_t j = 0; j < m; ++j) {
      const Vec3 o(fOx[j], fOy[j], fOz[j]), d(fDx[j], fDy[j], fDz[j]);
      const Vec3 a(fAx[j], fAy[j], fAz[j]), b(fBx[j], fBy[j], fBz[j]), c(fCx[j], fCy[j], fCz[j]);
      const Vec3 na(fNax[j], fNay[j], fNaz[j]), nb(fNbx[j], fNby[j], fNbz[j]),
          nc(fNcx[j], fNcy[j], fNcz[j]);
      Vec3 p, ng, ns;
      triangle_surface(a, b, c, fB1[j], fB2[j], d, smooth, na, nb, nc, p, ng, ns);
      if constexpr (AnySphere) {
        Vec3 sp, sn;
        sphere_surface(a, fRad[j], o, d, fT[j], sp, sn);
        const bool s = sphere[j] != 0;
        p = select3(s, sp, p);
        ng = select3(s, sn, ng);
        ns = select3(s, sn, ns);
      }
      bool front;
      Vec3 g, n;
      two_sided_normals(ng, ns, d, front, g, n);
      fPx[j] = p.x; fPy[j] = p.y; fPz[j] = p.z;
      fNgx[j] = g.x; fNgy[j] = g.y; fNgz[j] = g.z;
      fNsx[j] = n.x; fNsy[j] = n.y; fNsz[j] = n.z;
    }
  }

  /// Light samples: shadow rays and their contributions (shade_vertex's next-event loop).
  void light_samples(size_t m, const float* numbers) {
    const float scale = ctx.scene->offset_scale;
    PT_ROWS
    for (size_t j = 0; j < m; ++j) {
      const Vec3 o = offset_ray_origin(Vec3(fPx[j], fPy[j], fPz[j]), Vec3(fNgx[j], fNgy[j], fNgz[j]), scale);
      fSox[j] = o.x; fSoy[j] = o.y; fSoz[j] = o.z;
    }
    size_t k = 0;
    for (const LightUnit& u : lights.units) {
      const Light L = lights.lights[size_t(u.light)];
      // Product sampling's corner weights depend on the point and the light only: once per point
      // for all of the light's samples.
      const bool weighted = L.kind == LightKind::Area && lights.product_area_sampling;
      if (weighted) area_weights(L, m);
      for (int s = 0; s < u.samples; ++s, ++k) {
        // The light's kind is the same for the whole loop: dispatch outside it.
        switch (L.kind) {
          case LightKind::Area:
            if (weighted)
              light_sample(k, u.samples, m, numbers, [=](size_t j, const Vec3& p, const Vec3&, float a, float b) {
                const float w[4] = {fW0[j], fW1[j], fW2[j], fW3[j]};
                return area_light_sample_weighted(L, p, w, a, b, scale);
              });
            else
              light_sample(k, u.samples, m, numbers, [L, scale](size_t, const Vec3& p, const Vec3&, float a, float b) {
                return area_light_point(L, p, a, b, 1.f, scale);
              });
            break;
          case LightKind::Point:
            light_sample(k, u.samples, m, numbers, [L](size_t, const Vec3& p, const Vec3&, float, float) { return point_light_sample(L, p); });
            break;
          case LightKind::Directional:
            light_sample(k, u.samples, m, numbers, [L](size_t, const Vec3&, const Vec3&, float, float) { return directional_light_sample(L); });
            break;
          case LightKind::Ambient:
            light_sample(k, u.samples, m, numbers, [L](size_t, const Vec3&, const Vec3&, float a, float b) { return ambient_light_sample(L, a, b); });
            break;
          case LightKind::Triangle:
            break;  // never a light-list unit (fast_path excludes mesh lights)
        }
      }
    }
  }

  /// area_light_weights of light L at the batch's points, into rows W0..W3.
  void area_weights(const Light& L, size_t m) {
    PT_ROWS
#pragma GCC ivdep
    for (size_t j = 0; j < m; ++j) {
      float w[4];
      area_light_weights(L, Vec3(fPx[j], fPy[j], fPz[j]), Vec3(fNsx[j], fNsy[j], fNsz[j]), w);
      fW0[j] = w[0]; fW1[j] = w[1]; fW2[j] = w[2]; fW3[j] = w[3];
    }
  }

  /// Light sample k (one of `samples` of its light; sample(j, p, n, u1, u2) draws it for entry j)
  /// for the batch: light_sample_shadow over the rows.
  template <class SampleFn>
  void light_sample(size_t k, int samples, size_t m, const float* numbers, SampleFn sample) {
    const bool mis = mis_enabled(S);
    PT_ROWS
    const float* __restrict u1 = numbers + (kRowLight + 2 * k) * kRayChunk;
    const float* __restrict u2 = numbers + (kRowLight + 1 + 2 * k) * kRayChunk;
    const uint8_t* __restrict can_light = sc.can_light.data();
    const uint8_t* __restrict can_continue = sc.can_continue.data();
    float* __restrict ldx = lrow(k, kLDx);
    float* __restrict ldy = lrow(k, kLDy);
    float* __restrict ldz = lrow(k, kLDz);
    float* __restrict ltm = lrow(k, kLTmax);
    float* __restrict lcr = lrow(k, kLCr);
    float* __restrict lcg = lrow(k, kLCg);
    float* __restrict lcb = lrow(k, kLCb);
    uint8_t* __restrict ok = sc.light_ok.data() + k * kRayChunk;
    // The rows are distinct arrays of one scratch; g++ cannot prove it.
#pragma GCC ivdep
    for (size_t j = 0; j < m; ++j) {
      const Vec3 p(fPx[j], fPy[j], fPz[j]), ng(fNgx[j], fNgy[j], fNgz[j]), ns(fNsx[j], fNsy[j], fNsz[j]);
      const LightShadow sh = light_sample_shadow(sample(j, p, ns, u1[j], u2[j]), Vec3(fSox[j], fSoy[j], fSoz[j]), ng, ns,
                                                 Vec3(fBetaR[j], fBetaG[j], fBetaB[j]),
                                                 Vec3(fAlbR[j], fAlbG[j], fAlbB[j]) * kInvPi,  // diffuse_f
                                                 samples, mis & (can_continue[j] != 0));
      ok[j] = (can_light[j] != 0) & sh.ok;
      ldx[j] = sh.ray.d.x; ldy[j] = sh.ray.d.y; ldz[j] = sh.ray.d.z;
      ltm[j] = sh.ray.tmax;
      lcr[j] = sh.contrib.x; lcg[j] = sh.contrib.y; lcb[j] = sh.contrib.z;
    }
  }

  /// The cosine-sampled continuation (shade_vertex's diffuse_sample and bsdf_continuation).
  void continuations(size_t m, const float* numbers) {
    const float scale = ctx.scene->offset_scale;
    const float* __restrict lx = numbers + kRowCosX * kRayChunk;
    const float* __restrict ly = numbers + kRowCosY * kRayChunk;
    const float* __restrict lz = numbers + kRowCosZ * kRayChunk;
    PT_ROWS
    const uint8_t* __restrict cont = sc.can_continue.data();
    uint8_t* __restrict ok = sc.next_ok.data();
#pragma GCC ivdep
    for (size_t j = 0; j < m; ++j) {
      const Vec3 ng(fNgx[j], fNgy[j], fNgz[j]), ns(fNsx[j], fNsy[j], fNsz[j]);
      const BsdfSample bs = diffuse_sample(Vec3(fAlbR[j], fAlbG[j], fAlbB[j]), Vec3(lx[j], ly[j], lz[j]), ns);
      const Continuation c = bsdf_continuation(bs, Vec3(fPx[j], fPy[j], fPz[j]), ng, ns, Vec3(fBetaR[j], fBetaG[j], fBetaB[j]), scale);
      ok[j] = (cont[j] != 0) & c.ok;
      fNox[j] = c.ray.o.x; fNoy[j] = c.ray.o.y; fNoz[j] = c.ray.o.z;
      fNwx[j] = c.ray.d.x; fNwy[j] = c.ray.d.y; fNwz[j] = c.ray.d.z;
      fNbR[j] = c.beta.x; fNbG[j] = c.beta.y; fNbB[j] = c.beta.z;
      fNpdf[j] = c.pdf;
    }
  }
};
}  // namespace

void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths,
                 RayQueue& next, ShadowQueue& shadows) {
  next.clear();
  shadows.clear();
  const RenderSettings& S = *ctx.settings;
  const LightSet& lights = *ctx.lights;
  const size_t n = rays.size();
  // Sobol numbers of light sampling (not -H) and the BSDF, drawn in vectorized batches.
  size_t light_pairs = 0;
  for (const LightUnit& u : lights.units) light_pairs += size_t(u.samples);
  // Up to kMaxBatchPairs light samples per vertex the batch's rows stay within a few MiB per
  // thread; more (-l up to 65536) go one vertex at a time.
  constexpr size_t kMaxBatchPairs = 256;
  const bool batch = S.sampler == SamplerKind::Sobol && !S.hemisphere && light_pairs <= kMaxBatchPairs;
  // The batched vertex samples light-list lights (area, point, directional, ambient); emissive
  // triangles (the mesh light, picked by a third number) go one vertex at a time.
  bool list_lights = !lights.units.empty();
  for (const LightUnit& u : lights.units)
    list_lights = list_lights && u.kind == LightUnit::Kind::list && lights.lights[size_t(u.light)].kind != LightKind::Triangle;
  const bool fast_path = batch && list_lights && ctx.direct_enabled && S.mode == RenderMode::Path;
  thread_local ShadeScratch scratch;
  if (batch) scratch.reserve(light_pairs);
  FastShade fs{ctx, S, lights, scratch, light_pairs};
  // Entry i by shade_vertex's rules (numbers: its batch row of Sobol numbers, or none).
  auto shade_one = [&](size_t i, const float* numbers) {
    const uint32_t p = rays.path[i];
    shade_vertex(
        ctx, rays.ray(i), Hit{hits.t[i], hits.prim[i], hits.b1[i], hits.b2[i]}, p, paths,
        [&](const Ray& sr, const Vec3& c) { shadows.push(sr, p, c); }, [&](const Ray& nr) { next.push(nr, p); }, numbers,
        kRayChunk);
  };
  for (size_t i0 = 0; i0 < n; i0 += kRayChunk) {
    const size_t m = std::min(kRayChunk, n - i0);
    float* rows = scratch.rows.data();
    // Misses (camera rays past the scene's edge, bounce rays that leave it) need none of the
    // batch's numbers or rows: shade_vertex's rules for a miss draw no random number and queue no
    // ray, so they are shaded first and the batch takes the chunk's hits, in order (at[j]).
    uint32_t* __restrict at = scratch.at.data();
    size_t mh = 0;
    for (size_t j = 0; j < m; ++j) {
      const size_t i = i0 + j;
      if (hits.prim[i] != kNoHit) at[mh++] = uint32_t(j);
      else shade_one(i, nullptr);
    }
    if (mh == 0) continue;
    if (batch) {
      for (size_t j = 0; j < mh; ++j) {
        const uint32_t p = rays.path[i0 + at[j]];
        scratch.pixel[j] = paths.pixel[p];
        scratch.sample[j] = paths.sample[p];
        scratch.bounce[j] = paths.depth[p];
      }
      sobol_get2_many(S.seed, scratch.pixel.data(), scratch.sample.data(), scratch.bounce.data(), kSlotBsdf0, mh, rows,
                      rows + kRayChunk);
      cosine_directions(rows + kRowBsdfU * kRayChunk, rows + kRowBsdfV * kRayChunk, mh, rows + kRowCosX * kRayChunk,
                        rows + kRowCosY * kRayChunk, rows + kRowCosZ * kRayChunk);
      for (size_t k = 0; k < light_pairs; ++k)
        sobol_get2_many(S.seed, scratch.pixel.data(), scratch.sample.data(), scratch.bounce.data(),
                        uint32_t(kSlotLightBase + 3 * k), mh, rows + (kRowLight + 2 * k) * kRayChunk,
                        rows + (kRowLight + 1 + 2 * k) * kRayChunk);
    }
    if (fast_path) {
      fs.gather(rays, hits, paths, i0, at, mh);
      fs.surfaces(mh);
      fs.light_samples(mh, rows);
      fs.continuations(mh, rows);
    }
    for (size_t j = 0; j < mh; ++j) {
      const size_t i = i0 + at[j];
      const uint32_t p = rays.path[i];
      if (fast_path && scratch.fast[j]) {
        // In shade_vertex's order: the light samples, then the continuation.
        const int depth = paths.depth[p];
        if (depth + 1 > S.max_depth) continue;
        Ray sr;
        sr.o = Vec3(fs.row(kFSox)[j], fs.row(kFSoy)[j], fs.row(kFSoz)[j]);
        for (size_t k = 0; k < light_pairs; ++k) {
          if (!scratch.light_ok[k * kRayChunk + j]) continue;
          sr.d = Vec3(fs.lrow(k, kLDx)[j], fs.lrow(k, kLDy)[j], fs.lrow(k, kLDz)[j]);
          sr.tmax = fs.lrow(k, kLTmax)[j];
          shadows.push(sr, p, Vec3(fs.lrow(k, kLCr)[j], fs.lrow(k, kLCg)[j], fs.lrow(k, kLCb)[j]));
        }
        if (!scratch.next_ok[j]) continue;
        Ray nr;
        nr.o = Vec3(fs.row(kFNox)[j], fs.row(kFNoy)[j], fs.row(kFNoz)[j]);
        nr.d = Vec3(fs.row(kFNwx)[j], fs.row(kFNwy)[j], fs.row(kFNwz)[j]);
        paths.advance(p, Vec3(fs.row(kFNbR)[j], fs.row(kFNbG)[j], fs.row(kFNbB)[j]), fs.row(kFNpdf)[j], false,
                      Vec3(fs.row(kFNsx)[j], fs.row(kFNsy)[j], fs.row(kFNsz)[j]));
        next.push(nr, p);
        continue;
      }
      shade_one(i, batch ? rows + j : nullptr);
    }
  }
}

}  // namespace pt

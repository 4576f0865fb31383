#pragma once
// The layout of the shade stage's batches (render/stage_shade.cpp): the classes a chunk's entries
// are sorted into, the SoA rows of a batch and the scratch that holds them, and the vertex rules
// of one depth.
#include "render/vertex_rules.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace pt {

/// What shades an entry; the batch keeps each class's slots together, in this order. The light
/// samplers (diffuse, microfacet) come first among the hits, so that their slots are one range.
enum ShadeClass : uint8_t { kMiss, kDiffuse, kMicrofacet, kMirror, kGlass, kRefraction, kEmitterOnly, kClasses };

inline ShadeClass shade_class(MaterialKind k) {
  switch (k) {
    case MaterialKind::Diffuse: return kDiffuse;
    case MaterialKind::Microfacet: return kMicrofacet;
    case MaterialKind::Mirror: return kMirror;
    case MaterialKind::Glass: return kGlass;
    case MaterialKind::Refraction: return kRefraction;
    case MaterialKind::Emission: return kEmitterOnly;
  }
  return kEmitterOnly;
}

/// Float rows of one batch, kRayChunk slots each, declared once (STYLE.md's X-macro lists): the
/// row index kR<name> and, inside the steps' loops, the row pointer r<name> (PT_ROWS).
// clang-format off
#define PT_SHADE_FLOAT_ROWS(X)                                                                                   \
  /* ray, hit, path (O and T where there are spheres) */ X(Ox) X(Oy) X(Oz) X(Dx) X(Dy) X(Dz) X(T) X(B1) X(B2)     \
  X(BetaR) X(BetaG) X(BetaB) \
  /* triangle corners, or the sphere's centre in A */ X(Ax) X(Ay) X(Az) X(Bx) X(By) X(Bz)     \
  X(Cx) X(Cy) X(Cz) /* vertex normals */ X(Nax) X(Nay) X(Naz) X(Nbx) X(Nby) X(Nbz) X(Ncx) X(Ncy) X(Ncz)          \
  /* sphere radius, albedo */ X(Rad) X(AlbR) X(AlbG) X(AlbB)                                                       \
  /* surface point, two-sided normals, wo */ X(Px) X(Py) X(Pz) X(Ngx) X(Ngy) X(Ngz) X(Nsx) X(Nsy) X(Nsz)           \
  X(Wox) X(Woy) X(Woz) /* shadow-ray origin */ X(Sox) X(Soy) X(Soz)                                               \
  /* an area light's product-sampling corner weights */ X(W0) X(W1) X(W2) X(W3)                                 \
  /* an environment lookup or sample */ X(EnvX) X(EnvY) X(EnvZ) X(EnvR)      \
  X(EnvG) X(EnvB) X(EnvPdf)                                                                                       \
  /* a microfacet lobe */ X(MfAlpha) X(MfEtaR) X(MfEtaG) X(MfEtaB) X(MfKR) X(MfKG) X(MfKB)                       \
  /* a mirror's or dielectric's reflectance, transmittance, ior */ X(ReflR) X(ReflG) X(ReflB) X(TransR)       \
  X(TransG) X(TransB) X(Ior)                                                                                     \
  /* the BSDF's numbers and sample */ X(U) X(V) X(U3) X(Wix) X(Wiy) X(Wiz) X(WtR) X(WtG) X(WtB) X(BsPdf)          \
  /* continuation */ X(Nox) X(Noy) X(Noz) X(NbR) X(NbG) X(NbB) X(Npdf)
// clang-format on
#define PT_ROW_ENUM(name) kR##name,
enum FloatRow : uint32_t { PT_SHADE_FLOAT_ROWS(PT_ROW_ENUM) kFloatRows };
#define PT_ROW_POINTER(name) [[maybe_unused]] float* __restrict r##name = row(kR##name);
#define PT_ROWS PT_SHADE_FLOAT_ROWS(PT_ROW_POINTER)

/// Per-slot integer rows: where the entry came from, what it hit, and what it does.
// clang-format off
#define PT_SHADE_SLOT_ROWS(X)                                                                                     \
  X(uint32_t, Entry) X(uint32_t, Path) X(uint32_t, Pixel) X(uint32_t, Sample) X(uint32_t, Bounce)                  \
  /* the PixelSampler's fields */ X(uint64_t, Key) X(uint32_t, Seed) X(uint32_t, RevIndex)                          \
  X(uint32_t, Material) X(uint32_t, Prim) X(uint8_t, Specular) \
  X(uint8_t, Sphere) X(uint8_t, Front) X(uint8_t, Sees) X(uint8_t, Alive) /* by entry */ X(uint8_t, Lit) X(uint8_t, CanLight) \
  X(uint8_t, CanContinue) X(uint8_t, BsValid) X(uint8_t, BsDelta) X(uint8_t, NextOk) \
  /* the mesh light's triangle */ X(int32_t, Cell)
// clang-format on
#define PT_SLOT_POINTER(type, name) [[maybe_unused]] type* __restrict i##name = sc_.name.data();
#define PT_SLOTS PT_SHADE_SLOT_ROWS(PT_SLOT_POINTER)

/// Light samples (or -H probes) are taken this many at a time per vertex, so a batch's rows stay
/// within a few hundred KiB whatever -l is.
inline constexpr size_t kLightBlock = 16;
/// Rows of one light sample of a block: its numbers, the shadow ray's direction and tmax, the
/// contribution.
enum LightRow : uint32_t { kLU1, kLU2, kLU3, kLDx, kLDy, kLDz, kLTmax, kLCr, kLCg, kLCb, kLRows };

struct ShadeScratch {
// One slot past the chunk: classify's branch-free passes store there.
#define PT_SLOT_VECTOR(type, name) std::vector<type> name = std::vector<type>(kRayChunk + 1);
  PT_SHADE_SLOT_ROWS(PT_SLOT_VECTOR)
#undef PT_SLOT_VECTOR
  std::vector<uint8_t> cls = std::vector<uint8_t>(kRayChunk);
  std::vector<uint32_t> emitters = std::vector<uint32_t>(kRayChunk);
  std::vector<float> rows = std::vector<float>(size_t(kFloatRows) * kRayChunk);
  std::vector<float> light_rows = std::vector<float>(kLightBlock * kLRows * kRayChunk);
  std::vector<uint8_t> light_ok = std::vector<uint8_t>(kLightBlock * kRayChunk);
};

/// The vertex rules (render/vertex_rules.hpp) of one depth, worked out once per run of slots of
/// that depth (a wavefront queue holds one).
struct DepthRules {
  bool sees_diffuse = false, sees_specular = false;       ///< sees_emitters after either kind of bounce
  bool light = false;                                     ///< a non-delta hit takes light samples (and the depth cut)
  bool continue_diffuse = false, continue_delta = false;  ///< continues (and the depth cut)
  DepthRules(const StageContext& ctx, int d) {
    const RenderSettings& s = *ctx.settings;
    const bool cut = d + 1 <= s.max_depth;
    sees_diffuse = sees_emitters(s, d, false);
    sees_specular = sees_emitters(s, d, true);
    light = cut && samples_lights(ctx, d);
    continue_diffuse = cut && continues(s, d, false);
    continue_delta = cut && continues(s, d, true);
  }
};

/// One chunk of the shade stage's queues, shaded class by class (render/stage_shade.cpp; the light
/// samples' steps in render/stage_shade_lights.cpp).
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

  void shade(const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m, RayQueue& next, ShadowQueue& shadows);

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

  /// PixelSampler::get2(bounce, slot) of slots [b, e) into u, v (Sobol: in vectorized batches);
  /// draw1 the same for get1.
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
    PT_SLOTS
    if (b >= e) return;
    if (settings_.sampler == SamplerKind::Sobol) {
      sobol_get1_many(iSeed + b, iRevIndex + b, iBounce + b, slot, e - b, u + b);
      return;
    }
    for (size_t s = b; s < e; ++s) u[s] = sampler(s).get1(iBounce[s], slot);
  }

  // The steps, in the order shade() takes them.
  void classify(const HitQueue& hits, size_t i0, size_t m);
  void gather(const RayQueue& rays, const HitQueue& hits, const PathQueue& paths, size_t i0, size_t m);
  void vertex_flags(const DepthRules& rules, size_t s0, size_t s1);
  void lobes(size_t b, size_t e);
  void delta_lobes(size_t b, size_t e);
  void samplers(size_t m);
  void gather_corners(size_t b, size_t e);
  template <bool Normals>
  void gather_corners_of(size_t b, size_t e);
  void lights_in_front(const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m);
  void misses(PathQueue& paths, size_t e);
  void env_lookups(const EnvironmentMap& env, size_t e);
  void surfaces(size_t b, size_t e);
  template <bool AnySphere>
  void surfaces_of(size_t b, size_t e, bool smooth);
  void emission(const HitQueue& hits, size_t i0, PathQueue& paths);
  void bsdf_samples();
  template <class Store>
  void microfacet_samples(size_t b, size_t e, Store store);
  template <class Store>
  void delta_samples(Store store);
  void continuations(size_t b, size_t e);
  void light_block(size_t k0, size_t k1);
  void area_weights(const Light& L, size_t b, size_t e);
  void light_sample(const LightUnit& u, size_t kb, size_t b, size_t e);
  template <class SampleFn>
  void shadows_of(int samples, size_t kb, size_t b, size_t e, SampleFn sample);
  void probes(size_t kb, size_t b, size_t e);
  void push_shadows(size_t nk, size_t m, ShadowQueue& q);
  void push_continuations(PathQueue& paths, size_t m, RayQueue& q);
};

}  // namespace pt

#pragma once
// Counter-based randomness: every number is a pure function of (seed, pixel, sample, dimension),
// so images never depend on thread or queue order (DESIGN.md, Determinism).
#include "core/macros.hpp"

#include <cstddef>
#include <cstdint>

namespace pt {

/// 64-bit finalizer of SplitMix64 (Steele, Lea, Flood 2014).
inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// Float in [0, 1) from the top 24 bits.
inline float u01_from_bits(uint64_t bits) { return float(bits >> 40) * 0x1p-24f; }

/// Key of one (pixel, sample) path under a seed.
inline uint64_t sample_key(uint64_t seed, uint64_t pixel, uint64_t sample) {
  return mix64(mix64(seed ^ 0x9e3779b97f4a7c15ULL) ^ (pixel * 0xd1b54a32d192ed03ULL)) ^ mix64(sample + 0x632be59bd9b4e019ULL);
}

/// The number used at (bounce, slot) of a path: a pure function, no state to carry.
inline float rand_at(uint64_t key, uint32_t bounce, uint32_t slot) {
  return u01_from_bits(mix64(key ^ mix64((uint64_t(bounce) << 32) | slot)));
}

/// 32-bit integer hash (Wellons' "lowbias32", 2018).
inline uint32_t hash32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

inline uint32_t reverse_bits32(uint32_t x) {
  x = __builtin_bswap32(x);
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  return ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
}

/// Laine-Karras permutation: applied to bit-reversed values it is a nested uniform (Owen) scramble
/// of the original bits. Burley 2020, "Practical Hash-based Owen Scrambling", JCGT 9(4), listing 2.
inline uint32_t laine_karras(uint32_t x, uint32_t seed) {
  x += seed;
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return x;
}
inline uint32_t owen_scramble(uint32_t x, uint32_t seed) { return reverse_bits32(laine_karras(reverse_bits32(x), seed)); }

/// The second Sobol dimension (the x+1 polynomial: direction numbers v_k = v_{k-1} ^ (v_{k-1} >> 1),
/// v_0 = 2^31), bit-reversed (the domain the scrambler works in). Bit 31 - m of v_k is C(k, m) mod 2,
/// which is 1 exactly when the bits of m are a subset of those of k (Lucas), so bit m of the
/// reversed value is the XOR of the index's bits k over the supersets k of m: a superset-sum
/// transform over the 5-bit positions, one shift-and-mask step per position bit, with no table.
inline uint32_t sobol_dim1_reversed(uint32_t index) {
  uint32_t x = index;
  x ^= (x >> 1) & 0x55555555u;
  x ^= (x >> 2) & 0x33333333u;
  x ^= (x >> 4) & 0x0f0f0f0fu;
  x ^= (x >> 8) & 0x00ff00ffu;
  x ^= (x >> 16) & 0x0000ffffu;
  return x;
}

enum class SamplerKind : uint8_t { Sobol, Random };

/// Per-pixel sample stream. Sobol: each (bounce, slot) pair of dimensions is an Owen-scrambled
/// (0,2)-sequence over the pixel's sample indices, with the index itself shuffled per pair so the
/// pairs are decorrelated (Burley 2020, sec. 4); Random: independent hashed numbers. Both are pure
/// functions of (seed, pixel, sample, bounce, slot).
struct PixelSampler {
  uint64_t key = 0;
  uint32_t seed = 0, rev_index = 0;
  SamplerKind kind = SamplerKind::Sobol;
  static PixelSampler make(SamplerKind kind, uint64_t render_seed, uint32_t pixel, uint32_t sample) {
    PixelSampler s;
    s.kind = kind;
    if (kind == SamplerKind::Random) s.key = sample_key(render_seed, pixel, sample);
    s.seed = pixel_seed(render_seed, pixel);
    s.rev_index = reverse_bits32(sample);
    return s;
  }
  /// The Sobol scrambling seed of a pixel under a render seed.
  static uint32_t pixel_seed(uint64_t render_seed, uint32_t pixel) {
    return hash32(uint32_t(render_seed * 0x9e3779b9u) ^ hash32(pixel + 0x632be5abu));
  }
  uint32_t dim_seed(uint32_t bounce, uint32_t slot) const { return hash32(seed ^ (bounce * 0x9e3779b9u + slot * 0x85ebca6bu + 1u)); }
  /// The pair's shuffled sample index: i = owen_scramble(sample, ds) (Burley 2020, sec. 4).
  uint32_t shuffled(uint32_t ds) const { return reverse_bits32(laine_karras(rev_index, ds)); }
  static float to_unit(uint32_t x) { return float(x >> 8) * 0x1p-24f; }
  PT_FORCEINLINE float get1(uint32_t bounce, uint32_t slot) const {
    if (kind == SamplerKind::Random) return rand_at(key, bounce, slot);
    return sobol1(bounce, slot);
  }
  /// get1 of a Sobol sampler.
  PT_FORCEINLINE float sobol1(uint32_t bounce, uint32_t slot) const {
    const uint32_t ds = dim_seed(bounce, slot);
    // Sobol dimension 0 is the van der Corput radical inverse: reversed, it is the index itself.
    return to_unit(reverse_bits32(laine_karras(shuffled(ds), ds * 0x2c1b3c6du + 1u)));
  }
  PT_FORCEINLINE void get2(uint32_t bounce, uint32_t slot, float& u, float& v) const {
    if (kind == SamplerKind::Random) {
      u = rand_at(key, bounce, slot);
      v = rand_at(key, bounce, slot + 1);
      return;
    }
    sobol_pair(bounce, slot, u, v);
  }
  /// get2 of a Sobol sampler.
  PT_FORCEINLINE void sobol_pair(uint32_t bounce, uint32_t slot, float& u, float& v) const {
    const uint32_t ds = dim_seed(bounce, slot);
    const uint32_t i = shuffled(ds);
    u = to_unit(reverse_bits32(laine_karras(i, ds * 0x2c1b3c6du + 1u)));
    v = to_unit(reverse_bits32(laine_karras(sobol_dim1_reversed(i), ds * 0x297a2d39u + 3u)));
  }
};

/// PixelSampler::get2(bounce[i], slot) of n Sobol samplers given by their seed and rev_index
/// fields (made once for all of a vertex's pairs), in a loop g++ vectorizes.
inline void sobol_get2_many(const uint32_t* __restrict seed, const uint32_t* __restrict rev_index, const uint32_t* __restrict bounce,
                            uint32_t slot, size_t n, float* __restrict u, float* __restrict v) {
  for (size_t i = 0; i < n; ++i) {
    PixelSampler ps;
    ps.seed = seed[i];
    ps.rev_index = rev_index[i];
    ps.sobol_pair(bounce[i], slot, u[i], v[i]);
  }
}

/// PixelSampler::get1(bounce[i], slot) of n Sobol samplers given by their seed and rev_index
/// fields, in a loop g++ vectorizes.
inline void sobol_get1_many(const uint32_t* __restrict seed, const uint32_t* __restrict rev_index, const uint32_t* __restrict bounce,
                            uint32_t slot, size_t n, float* __restrict u) {
  for (size_t i = 0; i < n; ++i) {
    PixelSampler ps;
    ps.seed = seed[i];
    ps.rev_index = rev_index[i];
    u[i] = ps.sobol1(bounce[i], slot);
  }
}

/// PixelSampler::get2(bounce[i], slot) of the Sobol samplers of n (pixel, sample) pairs under one
/// render seed, for the shade and generate stages' batches: the sampler itself (sobol_pair), in a
/// loop g++ vectorizes (integer multiplies, shifts and masks).
inline void sobol_get2_many(uint64_t render_seed, const uint32_t* __restrict pixel, const uint32_t* __restrict sample,
                            const uint32_t* __restrict bounce, uint32_t slot, size_t n, float* __restrict u, float* __restrict v) {
  for (size_t i = 0; i < n; ++i)
    PixelSampler::make(SamplerKind::Sobol, render_seed, pixel[i], sample[i]).sobol_pair(bounce[i], slot, u[i], v[i]);
}

/// PixelSampler::get1(bounce[i], slot) of the Sobol samplers of n (pixel, sample) pairs under one
/// render seed, in a loop g++ vectorizes.
inline void sobol_get1_many(uint64_t render_seed, const uint32_t* __restrict pixel, const uint32_t* __restrict sample,
                            const uint32_t* __restrict bounce, uint32_t slot, size_t n, float* __restrict u) {
  for (size_t i = 0; i < n; ++i) u[i] = PixelSampler::make(SamplerKind::Sobol, render_seed, pixel[i], sample[i]).sobol1(bounce[i], slot);
}

/// O'Neill's PCG32 (XSH-RR), as RAYS.md specifies it for the benchmark ray sets.
struct Pcg32 {
  uint64_t state = 0, inc = 1;
  Pcg32(uint64_t initstate, uint64_t initseq) {
    state = 0;
    inc = (initseq << 1u) | 1u;
    next();
    state += initstate;
    next();
  }
  uint32_t next() {
    uint64_t old = state;
    state = old * 6364136223846793005ULL + inc;
    uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32 - rot) & 31));
  }
  double u01() { return next() * 0x1p-32; }
};

}  // namespace pt

#pragma once
// Counter-based randomness: every number is a pure function of (seed, pixel, sample, dimension),
// so images never depend on thread or queue order (DESIGN.md, Determinism).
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
  return mix64(mix64(seed ^ 0x9e3779b97f4a7c15ULL) ^ (pixel * 0xd1b54a32d192ed03ULL)) ^
         mix64(sample + 0x632be59bd9b4e019ULL);
}

/// The number used at (bounce, slot) of a path: a pure function, no state to carry.
inline float rand_at(uint64_t key, uint32_t bounce, uint32_t slot) {
  return u01_from_bits(mix64(key ^ mix64((uint64_t(bounce) << 32) | slot)));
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

#pragma once
// The one place the SIMD width and ISA are chosen (DESIGN.md). The BVH4 is 4 wide, so every kernel
// works on 4-lane float batches; xsimd picks the best instruction set that has them (SSE4.2/AVX
// encodings on x86-64, NEON on Arm).
#include <xsimd/xsimd.hpp>

#include "core/macros.hpp"

#include <cstdint>

namespace pt {

using vfloat4 = xsimd::make_sized_batch_t<float, 4>;
using vbool4 = xsimd::batch_bool<float, vfloat4::arch_type>;
using vuint4 = xsimd::batch<uint32_t, vfloat4::arch_type>;  ///< 4 lanes of bits (offsets, swizzle indices)
static_assert(vfloat4::size == 4, "the BVH4 needs 4-lane float batches");

/// Bit i set when lane i is true.
inline uint32_t lane_mask(const vbool4& b) {
#if defined(__SSE__)
  return uint32_t(_mm_movemask_ps(b));
#else
  alignas(16) bool lanes[4];
  b.store_aligned(lanes);
  return uint32_t(lanes[0]) | uint32_t(lanes[1]) << 1 | uint32_t(lanes[2]) << 2 | uint32_t(lanes[3]) << 3;
#endif
}

namespace detail {
struct SwapPairs {  // lanes 1 0 3 2
  static constexpr uint32_t get(unsigned i, unsigned) { return i ^ 1u; }
};
struct SwapHalves {  // lanes 2 3 0 1
  static constexpr uint32_t get(unsigned i, unsigned) { return i ^ 2u; }
};
}  // namespace detail

/// Bit i set when lane i holds the smallest value of v (two shuffles and two minimums).
inline uint32_t min_lanes(const vfloat4& v) {
  const vfloat4 m = xsimd::min(v, xsimd::swizzle(v, xsimd::make_batch_constant<vuint4, detail::SwapPairs>()));
  return lane_mask(v == xsimd::min(m, xsimd::swizzle(m, xsimd::make_batch_constant<vuint4, detail::SwapHalves>())));
}

}  // namespace pt

#pragma once
// The one place the SIMD width and ISA are chosen (DESIGN.md). The BVH4 is 4 wide, so every kernel
// works on 4-lane float batches; xsimd picks the best instruction set that has them (SSE4.2/AVX
// encodings on x86-64, NEON on Arm).
#include <xsimd/xsimd.hpp>

#include <cstdint>

#define PT_FORCEINLINE inline __attribute__((always_inline))

namespace pt {

using vfloat4 = xsimd::make_sized_batch_t<float, 4>;
using vbool4 = xsimd::batch_bool<float, vfloat4::arch_type>;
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

}  // namespace pt

#pragma once
// The one place the SIMD width and ISA are chosen (DESIGN.md). Triangle packs, rays and shading
// work on 4-lane float batches; a BVH node's child boxes on kNodeWidth lanes (8 with AVX). xsimd
// picks the best instruction set that has them (SSE4.2/AVX encodings on x86-64, NEON on Arm).
#include <xsimd/xsimd.hpp>

#include "core/macros.hpp"

#include <cstdint>
#include <type_traits>

namespace pt {

using vfloat4 = xsimd::make_sized_batch_t<float, 4>;
using vbool4 = xsimd::batch_bool<float, vfloat4::arch_type>;
using vuint4 = xsimd::batch<uint32_t, vfloat4::arch_type>;  ///< 4 lanes of bits (offsets, swizzle indices)
static_assert(vfloat4::size == 4, "triangle packs and rays need 4-lane float batches");

/// The BVH's node width: children per node, their boxes tested as one batch of kNodeWidth floats:
/// 8 (one AVX register) where the build targets AVX, else 4 (the same code on vfloat4). The CMake
/// option PT_NODE_WIDTH=4|8 overrides it (perf/README.md compares the two).
#if defined(PT_NODE_WIDTH)
static_assert(PT_NODE_WIDTH == 4 || PT_NODE_WIDTH == 8, "PT_NODE_WIDTH is 4 or 8");
inline constexpr int kNodeWidth = PT_NODE_WIDTH;
#elif defined(__AVX__)
inline constexpr int kNodeWidth = 8;
#else
inline constexpr int kNodeWidth = 4;
#endif
using vfloatN = xsimd::make_sized_batch_t<float, kNodeWidth>;
using vboolN = xsimd::batch_bool<float, vfloatN::arch_type>;
using vuintN = xsimd::batch<uint32_t, vfloatN::arch_type>;
static_assert(vfloatN::size == kNodeWidth, "node batches hold kNodeWidth lanes");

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

#if defined(__AVX__)
/// Bit i set when lane i of a node batch is true (8 lanes: the node width with AVX; at width 4 the
/// vbool4 overload serves).
template <class B, std::enable_if_t<std::is_same_v<B, vboolN> && !std::is_same_v<vboolN, vbool4>, int> = 0>
inline uint32_t lane_mask(const B& b) {
  return uint32_t(_mm256_movemask_ps(b));
}
#endif

namespace detail {
struct SwapPairs {  // lanes 1 0 3 2
  static constexpr uint32_t get(unsigned i, unsigned) { return i ^ 1u; }
};
struct SwapHalves {  // lanes 2 3 0 1
  static constexpr uint32_t get(unsigned i, unsigned) { return i ^ 2u; }
};
}  // namespace detail

/// Transposes the 4x4 matrix whose rows are a, b, c, d (row i becomes column i): two rounds of
/// lane interleaves, the second on 64-bit pairs.
inline void transpose4(vfloat4& a, vfloat4& b, vfloat4& c, vfloat4& d) {
  using vdouble2 = xsimd::batch<double, vfloat4::arch_type>;
  static_assert(vdouble2::size == 2, "two 64-bit lanes per 4-float batch");
  const vdouble2 ab_lo = xsimd::bitwise_cast<vdouble2>(xsimd::zip_lo(a, b)), ab_hi = xsimd::bitwise_cast<vdouble2>(xsimd::zip_hi(a, b));
  const vdouble2 cd_lo = xsimd::bitwise_cast<vdouble2>(xsimd::zip_lo(c, d)), cd_hi = xsimd::bitwise_cast<vdouble2>(xsimd::zip_hi(c, d));
  a = xsimd::bitwise_cast<vfloat4>(xsimd::zip_lo(ab_lo, cd_lo));  // a0 b0 c0 d0
  b = xsimd::bitwise_cast<vfloat4>(xsimd::zip_hi(ab_lo, cd_lo));  // a1 b1 c1 d1
  c = xsimd::bitwise_cast<vfloat4>(xsimd::zip_lo(ab_hi, cd_hi));  // a2 b2 c2 d2
  d = xsimd::bitwise_cast<vfloat4>(xsimd::zip_hi(ab_hi, cd_hi));  // a3 b3 c3 d3
}

/// Bit i set when lane i holds the smallest value of v (two shuffles and two minimums).
inline uint32_t min_lanes(const vfloat4& v) {
  const vfloat4 m = xsimd::min(v, xsimd::swizzle(v, xsimd::make_batch_constant<vuint4, detail::SwapPairs>()));
  return lane_mask(v == xsimd::min(m, xsimd::swizzle(m, xsimd::make_batch_constant<vuint4, detail::SwapHalves>())));
}

#if defined(__AVX__)
/// Bit i set when lane i of a node batch holds its smallest value (8 lanes, as lane_mask above).
template <class V, std::enable_if_t<std::is_same_v<V, vfloatN> && !std::is_same_v<vfloatN, vfloat4>, int> = 0>
inline uint32_t min_lanes(const V& v) {
  __m256 m = _mm256_min_ps(v, _mm256_permute_ps(v, 0xb1));  // lanes 1 0 3 2 in each half
  m = _mm256_min_ps(m, _mm256_permute_ps(m, 0x4e));         // lanes 2 3 0 1 in each half
  m = _mm256_min_ps(m, _mm256_permute2f128_ps(m, m, 1));    // the halves swapped
  return uint32_t(_mm256_movemask_ps(_mm256_cmp_ps(v, m, _CMP_EQ_OQ)));
}
#endif

}  // namespace pt

#pragma once
// One ray against the child boxes of a BVH node: the conservative slab test (Ize 2013,
// JCGT 2(2)) with near/far planes chosen by the ray's octant.
#include "accel/bvh.hpp"
#include "core/math.hpp"
#include "core/simd.hpp"

namespace pt {

/// Ize 2013's scale of far distances (DESIGN.md): 1 + 2 * gamma(3).
inline constexpr float kFarScale = 1.0f + 2.0f * gamma(3);
/// Bytes per row of WideNode::bounds: the far row of an axis is its near row's offset ^ kRowBytes.
inline constexpr uint32_t kRowBytes = uint32_t(sizeof(float)) * kNodeWidth;
static_assert((kRowBytes & (kRowBytes - 1)) == 0, "rows of a power-of-two size: near ^ kRowBytes is far");

/// Far-plane distances are computed with reciprocals scaled by this (and tmax by kFarScale), so
/// that the scale costs no multiply on the node test's dependent chain. Still conservative (Ize
/// 2013's argument with one more rounding): a far distance t = (b - o) * (inv * s) carries four
/// roundings, t >= t_exact * s * (1 - u)^4 >= t_exact * (1 + 6u) for s = 1 + 10u (u = 2^-24), while
/// a near distance carries three, t <= t_exact * (1 + 3u); so a box whose exact near distance is at
/// most its exact far distance always passes. 1 + 2 * gamma(3) (1 + 6u) would not be enough here.
inline constexpr float kFarInvScale = 1.0f + 2.0f * gamma(5);

/// Per-ray constants for box tests, computed 4 lanes at a time from the ray's floats (the 4th lane
/// is scratch). The node test computes (org - bound) * -inv, which equals (bound - org) * inv bit
/// for bit and lets the bound be the subtraction's memory operand.
struct BoxRay {
  alignas(16) float org[4];
  /// The origin the far planes are measured from: org, except on an axis whose direction component
  /// is (nearly) zero, where it moves 2 ulps (at least 1e-10) away from the far plane. A ray lying
  /// in a face plane of a box (o.x == hi.x, d.x == 0) is then inside that slab for every t, as
  /// the exact test says, instead of leaving it at t = 0 ((hi - o) * inv = 0 with the finite
  /// reciprocal); far planes within that distance of the origin count as touched (conservative).
  alignas(16) float org_far[4];
  alignas(16) float near_inv[4];     ///< -inv, inv the direction's reciprocal (safe_inverse)
  alignas(16) float far_inv[4];      ///< -inv * kFarInvScale
  alignas(16) uint32_t near_off[4];  ///< byte offset of the near planes' row in WideNode::bounds, per axis (the far row: ^ kRowBytes)
  BoxRay() = default;
  /// The reciprocal of d = (d.xyz, scratch) with a huge finite stand-in for (nearly) zero
  /// components, which are marked in flat: (bound - org) * inv is then huge or 0, never the NaN of
  /// 0 * inf (the 0 of a far plane through the origin: org_far).
  static PT_FORCEINLINE vfloat4 safe_inverse(vfloat4 d, vbool4& flat) {
    const vfloat4 tiny(1e-30f);
    flat = xsimd::abs(d) < tiny;
    return vfloat4(1.0f) / xsimd::select(flat, (d & vfloat4(-0.f)) | tiny, d);
  }
  explicit BoxRay(const Ray& r) {
    const vfloat4 o = vfloat4::load_unaligned(&r.o.x);  // o.xyz, d.x
    const vfloat4 d = vfloat4::load_unaligned(&r.d.x);  // d.xyz, tmin
    vbool4 flat;
    const vfloat4 iv = safe_inverse(d, flat);
    o.store_aligned(org);
    const vfloat4 nudge = xsimd::max(xsimd::abs(o) * vfloat4(0x1p-22f), vfloat4(1e-10f)) | (iv & vfloat4(-0.f));
    xsimd::select(flat, o - nudge, o).store_aligned(org_far);
    (-iv).store_aligned(near_inv);
    (-iv * vfloat4(kFarInvScale)).store_aligned(far_inv);
    // Two rows per axis, plus one row (the upper) where the direction is negative: iv's sign bit
    // (iv is never -0 or NaN, so its sign bit is iv < 0) times kRowBytes.
    const vuint4 upper = (xsimd::bitwise_cast<vuint4>(iv) >> 31) * vuint4(kRowBytes);
    alignas(16) static constexpr uint32_t kAxisRow[4] = {0u, 2 * kRowBytes, 4 * kRowBytes, 6 * kRowBytes};
    (upper + vuint4::load_aligned(kAxisRow)).store_aligned(near_off);
  }
};

/// Distances to a node's kNodeWidth child boxes; returns the mask of boxes the ray overlaps in
/// [tmin, tmax].
/// tnear holds the entry distances of those boxes and +inf in the other lanes.
PT_FORCEINLINE uint32_t intersect_node(const WideNode& n, const BoxRay& br, float tmin, float tmax, vfloatN& tnear) {
  const vfloatN ox(br.org[0]), oy(br.org[1]), oz(br.org[2]);
  const vfloatN nx(br.near_inv[0]), ny(br.near_inv[1]), nz(br.near_inv[2]);
  const vfloatN fx(br.far_inv[0]), fy(br.far_inv[1]), fz(br.far_inv[2]);
  const vfloatN qx(br.org_far[0]), qy(br.org_far[1]), qz(br.org_far[2]);
  const char* b = reinterpret_cast<const char*>(n.bounds);
  auto row = [b](uint32_t off) { return vfloatN::load_aligned(reinterpret_cast<const float*>(b + off)); };
  const vfloatN tx0 = (ox - row(br.near_off[0])) * nx;
  const vfloatN ty0 = (oy - row(br.near_off[1])) * ny;
  const vfloatN tz0 = (oz - row(br.near_off[2])) * nz;
  const vfloatN tx1 = (qx - row(br.near_off[0] ^ kRowBytes)) * fx;
  const vfloatN ty1 = (qy - row(br.near_off[1] ^ kRowBytes)) * fy;
  const vfloatN tz1 = (qz - row(br.near_off[2] ^ kRowBytes)) * fz;
  const vfloatN tn = xsimd::max(xsimd::max(tx0, ty0), xsimd::max(tz0, vfloatN(tmin)));
  const vfloatN tfar = xsimd::min(xsimd::min(tx1, ty1), xsimd::min(tz1, vfloatN(tmax * kFarScale)));
  const vboolN hit = tn <= tfar;
  tnear = xsimd::select(hit, tn, vfloatN(kInf));
  return lane_mask(hit);
}

}  // namespace pt

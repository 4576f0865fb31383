#pragma once
// One ray against a Tri4 pack: the watertight test (Woop et al. 2013) in SIMD, bit-identical to
// intersect_triangle.
#include "accel/bvh.hpp"
#include "accel/intersect.hpp"
#include "core/simd.hpp"

namespace pt {

/// Watertight test of one ray against a Tri4 pack's lanes in `lanes`: mask of hits in [tmin, tmax],
/// with t and barycentrics per lane. Lanes whose float edge function is exactly 0 are redone by the
/// scalar reference (its double fallback), so answers match intersect_triangle bit for bit.
PT_FORCEINLINE uint32_t intersect_tri4(const Tri4& p, const Ray& r, const WatertightRay& w, float tmax, float* t_out, float* b1_out,
                                       float* b2_out,  // 16-byte aligned arrays of 4
                                       uint32_t lanes = 0xfu) {
  const float* o = &r.o.x;  // indexed as an array: glm's operator[] is a switch (branches on kx)
  const vfloat4 ox(o[w.kx]), oy(o[w.ky]), oz(o[w.kz]);
  const vfloat4 sx(w.sx), sy(w.sy), sz(w.sz);
  const vfloat4 Ax = vfloat4::load_aligned(p.v[0][w.kx]) - ox, Ay = vfloat4::load_aligned(p.v[0][w.ky]) - oy,
                Az = vfloat4::load_aligned(p.v[0][w.kz]) - oz;
  const vfloat4 Bx = vfloat4::load_aligned(p.v[1][w.kx]) - ox, By = vfloat4::load_aligned(p.v[1][w.ky]) - oy,
                Bz = vfloat4::load_aligned(p.v[1][w.kz]) - oz;
  const vfloat4 Cx = vfloat4::load_aligned(p.v[2][w.kx]) - ox, Cy = vfloat4::load_aligned(p.v[2][w.ky]) - oy,
                Cz = vfloat4::load_aligned(p.v[2][w.kz]) - oz;
  const vfloat4 ax = Ax - sx * Az, ay = Ay - sy * Az;
  const vfloat4 bx = Bx - sx * Bz, by = By - sy * Bz;
  const vfloat4 cx = Cx - sx * Cz, cy = Cy - sy * Cz;
  const vfloat4 U = cx * by - cy * bx, V = ax * cy - ay * cx, W = bx * ay - by * ax;
  const vfloat4 zero(0.f);
  const vbool4 neg = (U < zero) | (V < zero) | (W < zero);
  const vbool4 pos = (U > zero) | (V > zero) | (W > zero);
  const vbool4 edge_zero = (U == zero) | (V == zero) | (W == zero);
  const vbool4 inside = !(neg & pos);
  // Most packs miss every lane: stop before the depth and the division.
  const uint32_t redo = lane_mask(edge_zero) & lanes;
  if (!((lane_mask(inside) & lanes) | redo)) return 0;
  const vfloat4 det = U + V + W;
  const vfloat4 T = U * (sz * Az) + V * (sz * Bz) + W * (sz * Cz);
  const vfloat4 inv = vfloat4(1.f) / det;
  const vfloat4 t = T * inv;
  const vbool4 ok = inside & (det != zero) & (t >= vfloat4(r.tmin)) & (t <= vfloat4(tmax));
  t.store_aligned(t_out);
  (V * inv).store_aligned(b1_out);
  (W * inv).store_aligned(b2_out);
  uint32_t mask = lane_mask(ok & (!edge_zero)) & lanes;
  if (redo) {
    Ray rr = r;
    rr.tmax = tmax;
    for (int lane = 0; lane < 4; ++lane) {
      if (!(redo >> lane & 1)) continue;
      Vec3 v0(p.v[0][0][lane], p.v[0][1][lane], p.v[0][2][lane]);
      Vec3 v1(p.v[1][0][lane], p.v[1][1][lane], p.v[1][2][lane]);
      Vec3 v2(p.v[2][0][lane], p.v[2][1][lane], p.v[2][2][lane]);
      if (intersect_triangle(rr, w, v0, v1, v2, t_out[lane], b1_out[lane], b2_out[lane])) mask |= 1u << lane;
    }
  }
  return mask;
}

}  // namespace pt

#pragma once
// Scalar reference ray/primitive tests. The SIMD leaf kernels compute bit-identical answers.
#include "core/math.hpp"
#include "core/simd.hpp"
#include "scene/scene.hpp"

#include <utility>
#include <vector>

namespace pt {

inline constexpr uint32_t kNoHit = 0xffffffffu;
inline constexpr uint32_t kSphereBit = 0x80000000u;  ///< prim id of sphere i: i | kSphereBit

/// A primitive's id as hits, leaves and queues store it (a plain uint32_t there, for the SIMD
/// walks and the SoA arrays): triangle i is i, sphere i is i with kSphereBit set. Every reading
/// and making of those bits goes through this type.
struct PrimId {
  uint32_t bits = kNoHit;
  static constexpr PrimId triangle(uint32_t i) { return {i}; }
  static constexpr PrimId sphere(uint32_t i) { return {i | kSphereBit}; }
  constexpr bool is_sphere() const { return (bits & kSphereBit) != 0; }
  /// The index among the scene's triangles or spheres.
  constexpr uint32_t index() const { return bits & ~kSphereBit; }
};

struct Hit {
  float t = kInf;
  uint32_t prim = kNoHit;
  float b1 = 0.f, b2 = 0.f;  ///< barycentrics of vertices 1 and 2 (triangles)
  bool valid() const { return prim != kNoHit; }
};

/// Closest-hit tie rule shared by every kernel: smaller t wins, equal t goes to the smaller id.
inline bool closer(float t, uint32_t prim, const Hit& h) { return t < h.t || (t == h.t && prim < h.prim); }

/// Per-ray constants of the watertight test (Woop, Benthin, Wald 2013, JCGT 2(1)).
struct WatertightRay {
  int kx = 0, ky = 1, kz = 2;
  float sx = 0.f, sy = 0.f, sz = 1.f;
  WatertightRay() = default;
  PT_FORCEINLINE explicit WatertightRay(const Vec3& dir) {
    const float d[3] = {dir.x, dir.y, dir.z};
    const float ax = std::fabs(d[0]), ay = std::fabs(d[1]), az = std::fabs(d[2]);
    // kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2), kx and ky the next axes cyclically,
    // swapped when d[kz] < 0: as integer arithmetic on the comparisons, without branches (the
    // axis comparisons of random directions mispredict).
    const int xy = ax > ay, xz = ax > az, yz = ay > az;
    kz = 2 - 2 * (xy & xz) - ((xy ^ 1) & yz);
    const int nx = 0x021 >> (4 * kz) & 15, ny = 0x102 >> (4 * kz) & 15;  // (kz + 1) % 3, (kz + 2) % 3
    const int swap = -int(d[kz] < 0.f), diff = (nx ^ ny) & swap;
    kx = nx ^ diff;
    ky = ny ^ diff;
    sx = d[kx] / d[kz];
    sy = d[ky] / d[kz];
    sz = 1.0f / d[kz];
  }
};

/// Edge functions redone in double when a float one is exactly zero (the paper's fallback).
inline void watertight_edges_double(float ax, float ay, float bx, float by, float cx, float cy, float& u, float& v, float& w) {
  u = float(double(cx) * double(by) - double(cy) * double(bx));
  v = float(double(ax) * double(cy) - double(ay) * double(cx));
  w = float(double(bx) * double(ay) - double(by) * double(ax));
}

/// Returns true and fills t, b1, b2 when the ray hits triangle (v0, v1, v2) with tmin <= t <= tmax.
inline bool intersect_triangle(const Ray& r, const WatertightRay& w, const Vec3& v0, const Vec3& v1, const Vec3& v2, float& t_out,
                               float& b1_out, float& b2_out) {
  const Vec3 Av = v0 - r.o, Bv = v1 - r.o, Cv = v2 - r.o;
  const float *A = &Av.x, *B = &Bv.x, *C = &Cv.x;  // arrays: Vec3::operator[] is a switch
  const float ax = A[w.kx] - w.sx * A[w.kz], ay = A[w.ky] - w.sy * A[w.kz];
  const float bx = B[w.kx] - w.sx * B[w.kz], by = B[w.ky] - w.sy * B[w.kz];
  const float cx = C[w.kx] - w.sx * C[w.kz], cy = C[w.ky] - w.sy * C[w.kz];
  float U = cx * by - cy * bx, V = ax * cy - ay * cx, W = bx * ay - by * ax;
  if (U == 0.f || V == 0.f || W == 0.f) watertight_edges_double(ax, ay, bx, by, cx, cy, U, V, W);
  if ((U < 0.f || V < 0.f || W < 0.f) && (U > 0.f || V > 0.f || W > 0.f)) return false;
  const float det = U + V + W;
  if (det == 0.f) return false;
  const float az = w.sz * A[w.kz], bz = w.sz * B[w.kz], cz = w.sz * C[w.kz];
  const float T = U * az + V * bz + W * cz;
  const float inv = 1.0f / det;
  const float t = T * inv;
  if (!(t >= r.tmin && t <= r.tmax)) return false;
  t_out = t;
  b1_out = V * inv;
  b2_out = W * inv;
  return true;
}

/// Roots of a t^2 + b t + c = 0 without cancellation (Haines et al. 2019, Ray Tracing Gems ch. 7):
/// q = -(b + sign(b) sqrt(D)) / 2, t0 = c / q, t1 = q / a; returns false when there is none.
inline bool solve_quadratic_stable(double a, double b, double c, double& t0, double& t1) {
  double disc = b * b - 4 * a * c;
  if (disc < 0) return false;
  double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  t0 = c / q;
  t1 = q / a;
  if (t0 > t1) std::swap(t0, t1);
  return true;
}

/// Ray/sphere with the discriminant from r^2 - |f - (f.d/a) d|^2 (Ray Tracing Gems ch. 7, eq. 7.5).
inline bool intersect_sphere(const Ray& r, const Vec3& c, float radius, float& t_out) {
  const Vec3 f = r.o - c;
  const float a = glm::dot(r.d, r.d);
  const float b = -glm::dot(f, r.d);
  const Vec3 l = f + (b / a) * r.d;
  const float r2 = radius * radius;
  const float disc = r2 - glm::dot(l, l);
  if (disc < 0.f) return false;
  const float cc = glm::dot(f, f) - r2;
  const float q = b + std::copysign(std::sqrt(a * disc), b);
  float t0 = cc / q, t1 = q / a;
  if (q == 0.f) t0 = t1;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 >= r.tmin && t0 <= r.tmax) {
    t_out = t0;
    return true;
  }
  if (t1 >= r.tmin && t1 <= r.tmax) {
    t_out = t1;
    return true;
  }
  return false;
}

/// Reject rays that no kernel can answer meaningfully (NaN/Inf origin or direction, zero direction).
/// The ray's 8 floats are tested as two 4-lane batches (o.xyz d.x, d.yz tmin tmax): a few
/// instructions and one branch instead of eight scalar tests (it runs once per traced ray). This
/// form takes the two batches as loaded: a = (o.x, o.y, o.z, d.x), b = (d.y, d.z, tmin, tmax).
inline bool ray_is_valid(const vfloat4& a, const vfloat4& b) {
  const vfloat4 inf(kInf), zero(0.f);
  // finite: o.xyz, d.xyz (lanes 0-3 of a, 0-1 of b); not NaN: tmin, tmax (lanes 2-3 of b)
  const uint32_t finite = lane_mask(xsimd::abs(a) < inf) | lane_mask(xsimd::abs(b) < inf) << 4;
  const uint32_t ordered = lane_mask(b == b) << 4;
  const uint32_t nonzero_dir = (lane_mask(a != zero) & 8u) | (lane_mask(b != zero) & 3u);
  return ((finite & 0x3fu) | (ordered & 0xc0u)) == 0xffu && nonzero_dir != 0;
}
inline bool ray_is_valid(const Ray& r) {
  static_assert(sizeof(Ray) == 8 * sizeof(float), "Ray is o, d, tmin, tmax packed");
  const float* f = &r.o.x;
  return ray_is_valid(vfloat4::load_unaligned(f), vfloat4::load_unaligned(f + 4));
}

/// Where a hit landed: position, geometric normal (by winding, or outward for spheres) and
/// shading normal (interpolated when the mesh has normals).
struct SurfacePoint {
  Vec3 p, ng, ns;
  uint32_t material = 0;
};
/// Position, geometric and shading normal of a hit of triangle (a, b, c) at barycentrics (b1, b2),
/// with vertex normals na, nb, nc when `smooth`; pure arithmetic and branch-free, so the shade
/// stage's batches vectorize it (on gathered corners).
inline void triangle_surface(const Vec3& a, const Vec3& b, const Vec3& c, float b1, float b2, const Vec3& rd, bool smooth, const Vec3& na,
                             const Vec3& nb, const Vec3& nc, Vec3& p, Vec3& ng, Vec3& ns) {
  const float b0 = 1.f - b1 - b2;
  p = b0 * a + b1 * b + b2 * c;
  const Vec3 n = glm::cross(b - a, c - a);
  const float len = glm::length(n);
  ng = select3(len > 0.f, n / len, -rd);
  const Vec3 s = b0 * na + b1 * nb + b2 * nc;
  const float l2 = glm::length(s);
  ns = select3(smooth & (l2 > 0.f), s / l2, ng);
}

/// The same for a sphere of centre c and radius r hit at t along (o, d).
inline void sphere_surface(const Vec3& c, float r, const Vec3& o, const Vec3& d, float t, Vec3& p, Vec3& n) {
  const Vec3 q = o + t * d;
  n = glm::normalize(q - c);
  // Re-project onto the surface so the spawn offset starts from the sphere itself.
  p = c + n * r;
}

inline SurfacePoint surface_point_triangle(const TriangleSoA& tris, const Ray& r, const Hit& h) {
  SurfacePoint sp;
  const uint32_t i0 = tris.i0[h.prim], i1 = tris.i1[h.prim], i2 = tris.i2[h.prim];
  const bool smooth = tris.has_normals();
  const Vec3 na = smooth ? tris.normal(i0) : Vec3(0.f), nb = smooth ? tris.normal(i1) : Vec3(0.f),
             nc = smooth ? tris.normal(i2) : Vec3(0.f);
  triangle_surface(tris.vertex(i0), tris.vertex(i1), tris.vertex(i2), h.b1, h.b2, r.d, smooth, na, nb, nc, sp.p, sp.ng, sp.ns);
  sp.material = tris.material[h.prim];
  return sp;
}

inline SurfacePoint surface_point_sphere(const SphereSoA& spheres, const Ray& r, const Hit& h) {
  SurfacePoint sp;
  const uint32_t i = PrimId{h.prim}.index();
  sphere_surface(spheres.center(i), spheres.r[i], r.o, r.d, h.t, sp.p, sp.ng);
  sp.ns = sp.ng;
  sp.material = spheres.material[i];
  return sp;
}

inline SurfacePoint surface_point(const Scene& s, const Ray& r, const Hit& h) {
  return PrimId{h.prim}.is_sphere() ? surface_point_sphere(s.spheres, r, h) : surface_point_triangle(s.tris, r, h);
}

}  // namespace pt

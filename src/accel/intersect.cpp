#include "accel/intersect.hpp"

namespace pt {

Hit brute_force_closest(const Scene& s, const Ray& r) {
  Hit best;
  if (!ray_is_valid(r)) return best;
  Ray ray = r;
  const WatertightRay w(r.d);
  for (size_t i = 0; i < s.tris.size(); ++i) {
    Vec3 a, b, c;
    s.tris.corners(i, a, b, c);
    float t, b1, b2;
    if (intersect_triangle(ray, w, a, b, c, t, b1, b2) && closer(t, uint32_t(i), best)) {
      best = Hit{t, uint32_t(i), b1, b2};
      ray.tmax = t;
    }
  }
  for (size_t i = 0; i < s.spheres.size(); ++i) {
    float t;
    uint32_t id = uint32_t(i) | kSphereBit;
    if (intersect_sphere(ray, s.spheres.center(i), s.spheres.r[i], t) && closer(t, id, best)) {
      best = Hit{t, id, 0.f, 0.f};
      ray.tmax = t;
    }
  }
  return best;
}

bool brute_force_any(const Scene& s, const Ray& r) {
  if (!ray_is_valid(r)) return false;
  const WatertightRay w(r.d);
  for (size_t i = 0; i < s.tris.size(); ++i) {
    Vec3 a, b, c;
    s.tris.corners(i, a, b, c);
    float t, b1, b2;
    if (intersect_triangle(r, w, a, b, c, t, b1, b2)) return true;
  }
  for (size_t i = 0; i < s.spheres.size(); ++i) {
    float t;
    if (intersect_sphere(r, s.spheres.center(i), s.spheres.r[i], t)) return true;
  }
  return false;
}

SurfacePoint surface_point(const Scene& s, const Ray& r, const Hit& h) {
  SurfacePoint sp;
  if (h.prim & kSphereBit) {
    uint32_t i = h.prim & ~kSphereBit;
    Vec3 c = s.spheres.center(i);
    Vec3 p = r.o + h.t * r.d;
    Vec3 n = glm::normalize(p - c);
    // Re-project onto the surface so the spawn offset starts from the sphere itself.
    sp.p = c + n * s.spheres.r[i];
    sp.ng = sp.ns = n;
    sp.material = s.spheres.material[i];
    return sp;
  }
  const TriangleSoA& T = s.tris;
  const uint32_t i0 = T.i0[h.prim], i1 = T.i1[h.prim], i2 = T.i2[h.prim];
  const Vec3 a = T.vertex(i0), b = T.vertex(i1), c = T.vertex(i2);
  const float b0 = 1.f - h.b1 - h.b2;
  sp.p = b0 * a + h.b1 * b + h.b2 * c;
  Vec3 n = glm::cross(b - a, c - a);
  float len = glm::length(n);
  sp.ng = len > 0.f ? n / len : -r.d;
  sp.ns = sp.ng;
  if (T.has_normals()) {
    Vec3 ns = b0 * T.normal(i0) + h.b1 * T.normal(i1) + h.b2 * T.normal(i2);
    float l2 = glm::length(ns);
    if (l2 > 0.f) sp.ns = ns / l2;
  }
  sp.material = T.material[h.prim];
  return sp;
}

}  // namespace pt

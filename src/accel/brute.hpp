#pragma once
// No acceleration structure (--accel none): every ray against every primitive, four triangles at
// a time over the Tri4 packs the tree's leaves hold (the scene's triangles as SoA rows, built
// without spatial splits so that each appears once), then every sphere. The seed's baseline for
// what the BVH buys; the same answers as the tree (the same tests and tie rule).
#include "accel/walk.hpp"

namespace pt {

template <bool Tris, bool Spheres, bool Any>
PT_FORCEINLINE Hit brute_ray(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c, bool& hit) {
  hit = false;
  if (!ray_is_valid(ray)) {
    ++c.rejected_rays;
    return Hit{};
  }
  const WatertightRay wr(ray.d);
  float tmax = ray.tmax;
  Hit best;
  uint64_t tests = 0;
  if constexpr (Tris) {
    for (const Tri4& p : bvh.tri_packs()) {
      alignas(16) float t[4], b1[4], b2[4];
      uint32_t m = intersect_tri4(p, ray, wr, tmax, t, b1, b2);
      tests += p.prim_count();
      for (; m; m &= m - 1) {
        const int lane = __builtin_ctz(m);
        if (p.prim[lane] == kNoHit) continue;
        if constexpr (Any) {
          c.prim_tests += tests;
          hit = true;
          return best;
        }
        if (closer(t[lane], p.prim[lane], best)) {
          best = Hit{t[lane], p.prim[lane], b1[lane], b2[lane]};
          tmax = t[lane];
        }
      }
    }
  }
  if constexpr (Spheres) {
    Ray rr = ray;
    for (uint32_t s = 0; s < uint32_t(scene.spheres.size()); ++s) {
      rr.tmax = tmax;
      float t;
      ++tests;
      if (!intersect_sphere(rr, scene.spheres.center(s), scene.spheres.r[s], t)) continue;
      if constexpr (Any) {
        c.prim_tests += tests;
        hit = true;
        return best;
      }
      if (closer(t, PrimId::sphere(s).bits, best)) {
        best = Hit{t, PrimId::sphere(s).bits, 0.f, 0.f};
        tmax = t;
      }
    }
  }
  c.prim_tests += tests;
  hit = best.valid();
  return best;
}

template <bool Tris, bool Spheres>
Hit brute_closest(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool unused;
  return brute_ray<Tris, Spheres, false>(bvh, scene, ray, c, unused);
}
template <bool Tris, bool Spheres>
bool brute_any(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool hit;
  brute_ray<Tris, Spheres, true>(bvh, scene, ray, c, hit);
  return hit;
}
/// n rays one by one, with the signatures of the stream and packet kernels.
template <bool Tris, bool Spheres, bool Any>
void brute_many(const Bvh& bvh, const Scene& scene, const Ray* rays, size_t n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  for (size_t i = 0; i < n; ++i) {
    bool hit;
    const Hit h = brute_ray<Tris, Spheres, Any>(bvh, scene, rays[i], c, hit);
    if constexpr (Any)
      occluded[i] = hit;
    else
      hits[i] = h;
  }
}
template <bool Tris, bool Spheres, bool Any>
void brute_packet(const Bvh& bvh, const Scene& scene, const Ray* rays, int n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  brute_many<Tris, Spheres, Any>(bvh, scene, rays, size_t(n), hits, occluded, c);
}

}  // namespace pt

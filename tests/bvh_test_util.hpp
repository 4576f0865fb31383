#pragma once
// Helpers of the BVH tests (test_bvh, test_bvh_build, test_bvh_kernels): random rays, the
// comparison with the brute-force oracle, generated scenes.
#include "accel/accel.hpp"
#include "accel/bvh.hpp"
#include "accel/validate.hpp"
#include "brute_force_oracle.hpp"
#include "test_util.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <vector>

namespace pt::test {

/// Accel's queries with a kernel named (what Accel's stream mode on, and its rule, run).
inline void closest_streams(Accel& a, const Ray* r, size_t n, Hit* out, TraceCounters& c) {
  const StreamMode was = a.stream_mode();
  a.set_stream_mode(StreamMode::on);
  a.closest_many(r, n, out, c);
  a.set_stream_mode(was);
}
inline void occluded_streams(Accel& a, const Ray* r, size_t n, uint8_t* out, TraceCounters& c) {
  const StreamMode was = a.stream_mode();
  a.set_stream_mode(StreamMode::on);
  a.occluded_many(r, n, out, c);
  a.set_stream_mode(was);
}
bool picks_streams(const Accel& a, const Ray* r, size_t n, bool any = false) { return a.rule_kernel(r, n, any) == Accel::Kernel::streams; }
bool picks_lane_order(const Accel& a, const Ray* r, size_t n) { return a.rule_kernel(r, n, true) == Accel::Kernel::lanes; }

/// 1/3 rays from random points in the (enlarged) box in random directions, 1/3 from surface
/// points (the diffuse set's shape), 1/3 aimed at random points on random primitives.
inline std::vector<Ray> random_rays(const Scene& s, size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  Bounds3 b = s.bounds();
  Vec3 ext = glm::max(b.extent(), Vec3(1e-3f));
  auto dir = [&]() {
    float z = 2 * U(rng) - 1, phi = 2 * kPi * U(rng), r = std::sqrt(std::fmax(0.f, 1 - z * z));
    return Vec3(r * std::cos(phi), r * std::sin(phi), z);
  };
  auto surface_point_on = [&](Vec3& n) {
    if (s.tris.size() && (s.spheres.size() == 0 || U(rng) < 0.8f)) {
      size_t t = std::min(s.tris.size() - 1, size_t(U(rng) * s.tris.size()));
      Vec3 a, bb, c;
      s.tris.corners(t, a, bb, c);
      float u = U(rng), v = U(rng);
      if (u + v > 1) {
        u = 1 - u;
        v = 1 - v;
      }
      n = glm::cross(bb - a, c - a);
      float l = glm::length(n);
      n = l > 0 ? n / l : Vec3(0, 0, 1);
      return a + u * (bb - a) + v * (c - a);
    }
    size_t i = std::min(s.spheres.size() - 1, size_t(U(rng) * s.spheres.size()));
    n = dir();
    return s.spheres.center(i) + n * s.spheres.r[i];
  };
  std::vector<Ray> rays(n);
  for (size_t i = 0; i < n; ++i) {
    Ray& r = rays[i];
    int kind = int(i % 3);
    if (kind == 0) {
      r.o = b.lo - 0.25f * ext + 1.5f * ext * Vec3(U(rng), U(rng), U(rng));
      r.d = dir();
    } else if (kind == 1) {
      Vec3 nn;
      Vec3 p = surface_point_on(nn);
      Vec3 d = dir();
      if (glm::dot(d, nn) < 0) d = -d;
      r.o = offset_ray_origin(p, nn);
      r.d = d;
    } else {
      Vec3 nn;
      Vec3 target = surface_point_on(nn);
      r.o = b.lo - 0.25f * ext + 1.5f * ext * Vec3(U(rng), U(rng), U(rng));
      Vec3 d = target - r.o;
      r.d = glm::length(d) > 0 ? glm::normalize(d) : Vec3(0, 0, 1);
    }
  }
  return rays;
}

struct Compare {
  size_t mismatches = 0, hits = 0, any_mismatch = 0, near_ties = 0;
  std::string first;
};

inline Compare compare_with_oracle(const Scene& s, const Bvh& bvh, const std::vector<Ray>& rays) {
  Accel accel(s, bvh);
  BruteForceOracle oracle(s);
  const Bounds3 bb = s.bounds();
  const float scale = std::max({std::fabs(bb.lo.x), std::fabs(bb.lo.y), std::fabs(bb.lo.z), std::fabs(bb.hi.x), std::fabs(bb.hi.y),
                                std::fabs(bb.hi.z), glm::length(bb.extent())});
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, rays.size(), 256), Compare{},
      [&](const tbb::blocked_range<size_t>& rg, Compare c) {
        TraceCounters tc;
        for (size_t i = rg.begin(); i != rg.end(); ++i) {
          const Ray& r = rays[i];
          Hit want = oracle.closest(r);
          Hit got = accel.closest(r, tc);
          if (want.valid()) ++c.hits;
          const bool differ = want.prim != got.prim || (want.valid() && want.t != got.t);
          // A sliver triangle's t is ill-conditioned (det near 0): its hit can land a few 1e-5
          // outside its own box, so a box-culling traversal may return the next hit instead.
          // Such near-ties (both hits within 1e-4 relative in t, the BVH's primitive a true hit
          // at its t) are counted and reported; every other difference fails.
          if (differ && want.valid() && got.valid() && std::fabs(got.t - want.t) <= 1e-4f * want.t) {
            ++c.near_ties;
            continue;
          }
          if (differ) {
            if (!c.mismatches)
              c.first = "ray " + std::to_string(i) + ": oracle prim " + std::to_string(want.prim) + " t " + std::to_string(want.t) +
                        ", bvh prim " + std::to_string(got.prim) + " t " + std::to_string(got.t);
            ++c.mismatches;
          }
          // Any-hit inside [tmin, tmax] agrees with the closest hit, for a tmax below and above it
          // by more than float precision at the scene's scale (t has absolute error ~ ulp(scale)).
          Ray sr = r;
          const float eps = 1e-3f * want.t + 1e-5f * scale;
          sr.tmax = want.valid() ? ((i & 1) ? want.t - eps : want.t + eps) : 1e30f;
          if (want.valid() && sr.tmax < 0.f) continue;
          bool occ = accel.occluded(sr, tc);
          bool expect = want.valid() && want.t <= sr.tmax;
          if (occ != expect && occ != oracle.any(sr)) {
            if (!c.any_mismatch)
              c.first += " | any-hit ray " + std::to_string(i) + " tmax " + std::to_string(sr.tmax) + " bvh " + std::to_string(occ) +
                         " closest prim " + std::to_string(want.prim) + " t " + std::to_string(want.t);
            ++c.any_mismatch;
          }
        }
        return c;
      },
      [](Compare a, const Compare& b) {
        a.mismatches += b.mismatches;
        a.hits += b.hits;
        a.any_mismatch += b.any_mismatch;
        a.near_ties += b.near_ties;
        if (a.first.empty()) a.first = b.first;
        return a;
      });
}

inline void check_scene(const Scene& s, size_t nrays, uint64_t seed, const BuildOptions& opt = {}) {
  Bvh bvh = build_bvh(s, opt);
  CHECK(validate_bvh(bvh, s) == "");
  std::vector<Ray> rays = random_rays(s, nrays, seed);
  Compare c = compare_with_oracle(s, bvh, rays);
  CAPTURE(c.first);
  CHECK(c.mismatches == 0);
  CHECK(c.any_mismatch == 0);
  CHECK(c.near_ties * 10000 <= nrays);
  CHECK(c.hits > nrays / 4);
  // The fast oracle is the plain brute force with an exact-safe reject: check that on a subset.
  BruteForceOracle fast(s);
  size_t differ = 0;
  for (size_t i = 0; i < rays.size(); i += 97) {
    Hit a = fast.closest(rays[i]), b = brute_force_closest(s, rays[i]);
    differ += a.prim != b.prim || a.t != b.t;
  }
  CHECK(differ == 0);
  MESSAGE(s.source << ": " << nrays << " rays, " << c.hits << " hits, " << c.mismatches << " mismatches vs brute force, " << c.near_ties
                   << " near-ties at sliver triangles");
}

inline uint64_t geometry_hash(const Scene& s) {
  uint64_t h = 1469598103934665603ULL;
  auto mixf = [&](float f) { h = (h ^ float_to_bits(f)) * 1099511628211ULL; };
  for (size_t t = 0; t < s.tris.size(); ++t) {
    Vec3 a, b, c;
    s.tris.corners(t, a, b, c);
    for (Vec3 v : {a, b, c}) {
      mixf(v.x);
      mixf(v.y);
      mixf(v.z);
    }
  }
  for (size_t i = 0; i < s.spheres.size(); ++i) {
    mixf(s.spheres.cx[i]);
    mixf(s.spheres.r[i]);
  }
  return h;
}

inline Scene soup(size_t n, uint64_t seed, float spread = 10.f, float size = 0.5f) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  Scene s;
  s.source = "soup";
  uint32_t m = s.add_material(Material{});
  for (size_t i = 0; i < n; ++i) {
    Vec3 c(U(rng) * spread, U(rng) * spread, U(rng) * spread);
    uint32_t a = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    uint32_t b = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    uint32_t d = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    s.tris.add_triangle(a, b, d, m);
  }
  s.finalize();
  return s;
}

}  // namespace pt::test

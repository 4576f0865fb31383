#pragma once
// BVH4 traversal: one ray against four child boxes in SIMD, nearest child first, near/far planes
// by the ray's octant, the conservative slab test (Ize 2013, JCGT 2(2)); leaves test one ray
// against four triangles at once with the watertight test, bit-identical to intersect.hpp.
#include "accel/bvh4.hpp"
#include "accel/intersect.hpp"
#include "core/counters.hpp"
#include "core/simd.hpp"

#include <stdexcept>

namespace pt {

/// Per-ray constants for box tests.
struct BoxRay {
  float org[3], inv[3];
  int near_idx[3], far_idx[3];
  explicit BoxRay(const Ray& r) {
    for (int a = 0; a < 3; ++a) {
      org[a] = r.o[a];
      // A zero component gets a huge finite reciprocal: (bound - org) * inv is then +-inf or 0,
      // never the NaN of 0 * inf.
      float d = r.d[a];
      if (std::fabs(d) < 1e-30f) d = std::copysign(1e-30f, d);
      inv[a] = 1.0f / d;
      const int neg = inv[a] < 0.f;
      near_idx[a] = 2 * a + neg;
      far_idx[a] = 2 * a + 1 - neg;
    }
  }
};

/// Distances to the four child boxes; returns the mask of boxes the ray overlaps in [tmin, tmax].
PT_FORCEINLINE uint32_t intersect_node(const Node4& n, const BoxRay& br, float tmin, float tmax, vfloat4& tnear) {
  constexpr float kFarScale = 1.0f + 2.0f * gamma(3);
  const vfloat4 ox(br.org[0]), oy(br.org[1]), oz(br.org[2]);
  const vfloat4 ix(br.inv[0]), iy(br.inv[1]), iz(br.inv[2]);
  const vfloat4 tx0 = (vfloat4::load_aligned(n.bounds[br.near_idx[0]]) - ox) * ix;
  const vfloat4 ty0 = (vfloat4::load_aligned(n.bounds[br.near_idx[1]]) - oy) * iy;
  const vfloat4 tz0 = (vfloat4::load_aligned(n.bounds[br.near_idx[2]]) - oz) * iz;
  const vfloat4 tx1 = (vfloat4::load_aligned(n.bounds[br.far_idx[0]]) - ox) * ix;
  const vfloat4 ty1 = (vfloat4::load_aligned(n.bounds[br.far_idx[1]]) - oy) * iy;
  const vfloat4 tz1 = (vfloat4::load_aligned(n.bounds[br.far_idx[2]]) - oz) * iz;
  tnear = xsimd::max(xsimd::max(tx0, ty0), xsimd::max(tz0, vfloat4(tmin)));
  const vfloat4 tfar = xsimd::min(xsimd::min(tx1, ty1), xsimd::min(tz1, vfloat4(tmax))) * vfloat4(kFarScale);
  return lane_mask(tnear <= tfar);
}

/// Watertight test of one ray against a Tri4 pack: mask of hits in [tmin, tmax], with t and
/// barycentrics per lane. Lanes whose float edge function is exactly 0 are redone by the scalar
/// reference (its double fallback), so answers match intersect_triangle bit for bit.
PT_FORCEINLINE uint32_t intersect_tri4(const Tri4& p, const Ray& r, const WatertightRay& w, float tmax,
                               float* t_out, float* b1_out, float* b2_out) {  // 16-byte aligned arrays of 4
  const vfloat4 ox(r.o[w.kx]), oy(r.o[w.ky]), oz(r.o[w.kz]);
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
  const vfloat4 det = U + V + W;
  const vfloat4 T = U * (sz * Az) + V * (sz * Bz) + W * (sz * Cz);
  const vfloat4 inv = vfloat4(1.f) / det;
  const vfloat4 t = T * inv;
  const vbool4 ok = (!(neg & pos)) & (det != zero) & (t >= vfloat4(r.tmin)) & (t <= vfloat4(tmax));
  t.store_aligned(t_out);
  (V * inv).store_aligned(b1_out);
  (W * inv).store_aligned(b2_out);
  uint32_t mask = lane_mask(ok & (!edge_zero));
  uint32_t redo = lane_mask(edge_zero);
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

/// The children whose boxes the ray overlaps (mask), nearest first: at most 4, insertion sort.
/// Returns how many; refs/dists are filled in order.
PT_FORCEINLINE int sort_hit_children(const Node4& n, uint32_t mask, const vfloat4& tn, ChildRef refs[4], float dists[4]) {
  alignas(16) float d[4];
  tn.store_aligned(d);
  int k = 0;
  for (int i = 0; i < 4; ++i) {
    if (!(mask >> i & 1)) continue;
    int j = k++;
    while (j > 0 && dists[j - 1] > d[i]) {
      dists[j] = dists[j - 1];
      refs[j] = refs[j - 1];
      --j;
    }
    dists[j] = d[i];
    refs[j] = n.child[i];
  }
  return k;
}

/// Entry distances are rounded like exit distances; culling against the closest hit allows for it
/// so that hits at equal t (shared edges) in another subtree are still found (tie rule).
inline constexpr float kCullScale = 1.0f + 2.0f * gamma(3);

/// The leaf record every leaf of a triangle-only tree shares: one pack, no spheres.
inline constexpr LeafRecord kOnePackLeaf{0, 1, 0, 0};

struct TraversalStack {
  static constexpr int kSize = 256;
  ChildRef ref[kSize];
  float tnear[kSize];
};

/// Closest hit. Tris/Spheres compile the primitive kinds the scene has; Stats counts node visits
/// and primitive tests into c.
template <bool Tris, bool Spheres, bool Stats>
Hit closest_hit(const Bvh4& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  Hit best;
  if (bvh.root == kEmptyChild) return best;
  if (!ray_is_valid(ray)) {
    ++c.rejected_rays;
    return best;
  }
  const BoxRay br(ray);
  const WatertightRay wr(ray.d);
  float tmax = ray.tmax;
  TraversalStack st;
  int sp = 0;
  ChildRef cur = bvh.root;
  uint64_t nodes = 0, tests = 0;
  while (true) {
    if (!(cur & kLeafBit)) {
      const Node4& n = bvh.nodes[cur];
      ++nodes;
      vfloat4 tn;
      uint32_t mask = intersect_node(n, br, ray.tmin, tmax, tn);
      if (mask) {
        ChildRef cr[4];
        float cd[4];
        const int k = sort_hit_children(n, mask, tn, cr, cd);
        for (int i = k - 1; i >= 1; --i) {
          st.ref[sp] = cr[i];
          st.tnear[sp] = cd[i];
          ++sp;
        }
        cur = cr[0];
        if (!(cur & kLeafBit)) {
          __builtin_prefetch(&bvh.nodes[cur]);
          __builtin_prefetch(reinterpret_cast<const char*>(&bvh.nodes[cur]) + 64);
        }
        continue;
      }
    } else {
      // Triangle-only trees hold one Tri4 pack per leaf, stored at the leaf's index.
      const LeafRecord& L = (Tris && !Spheres) ? kOnePackLeaf : bvh.leaves[cur & ~kLeafBit];
      const uint32_t first = (Tris && !Spheres) ? (cur & ~kLeafBit) : L.tri_first;
      if constexpr (Tris) {
        for (uint32_t k = 0; k < L.tri_count; ++k) {
          const Tri4& p = bvh.tri_packs[first + k];
          alignas(16) float t[4], b1[4], b2[4];
          uint32_t m = intersect_tri4(p, ray, wr, tmax, t, b1, b2);
          if constexpr (Stats)
            for (int lane = 0; lane < 4; ++lane) tests += p.prim[lane] != kNoHit;
          while (m) {
            int lane = __builtin_ctz(m);
            m &= m - 1;
            if (p.prim[lane] != kNoHit && closer(t[lane], p.prim[lane], best)) {
              best = Hit{t[lane], p.prim[lane], b1[lane], b2[lane]};
              tmax = t[lane];
            }
          }
        }
      }
      if constexpr (Spheres) {
        Ray rr = ray;
        for (uint32_t k = 0; k < L.sph_count; ++k) {
          uint32_t s = bvh.sphere_order[L.sph_first + k];
          rr.tmax = tmax;
          float t;
          if constexpr (Stats) ++tests;
          if (intersect_sphere(rr, scene.spheres.center(s), scene.spheres.r[s], t) && closer(t, s | kSphereBit, best)) {
            best = Hit{t, s | kSphereBit, 0.f, 0.f};
            tmax = t;
          }
        }
      }
    }
    // Pop the next child still in front of the closest hit.
    do {
      if (sp == 0) goto done;
      --sp;
    } while (st.tnear[sp] > tmax * kCullScale);
    cur = st.ref[sp];
  }
done:
  if constexpr (Stats) {
    c.nodes_visited += nodes;
    c.prim_tests += tests;
  }
  return best;
}

/// Any hit in [tmin, tmax] (shadow rays).
template <bool Tris, bool Spheres, bool Stats>
bool any_hit(const Bvh4& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  if (bvh.root == kEmptyChild) return false;
  if (!ray_is_valid(ray)) {
    ++c.rejected_rays;
    return false;
  }
  const BoxRay br(ray);
  const WatertightRay wr(ray.d);
  TraversalStack st;
  int sp = 0;
  ChildRef cur = bvh.root;
  uint64_t nodes = 0, tests = 0;
  bool hit = false;
  while (true) {
    if (!(cur & kLeafBit)) {
      const Node4& n = bvh.nodes[cur];
      ++nodes;
      vfloat4 tn;
      uint32_t mask = intersect_node(n, br, ray.tmin, ray.tmax, tn);
      if (mask) {
        if (!(mask & (mask - 1))) {
          cur = n.child[__builtin_ctz(mask)];
          continue;
        }
        // Nearest child first: occluders near the origin (the usual case) are found sooner.
        ChildRef cr[4];
        float cd[4];
        const int k = sort_hit_children(n, mask, tn, cr, cd);
        for (int i = k - 1; i >= 1; --i) st.ref[sp++] = cr[i];
        cur = cr[0];
        continue;
      }
    } else {
      const LeafRecord& L = (Tris && !Spheres) ? kOnePackLeaf : bvh.leaves[cur & ~kLeafBit];
      const uint32_t first = (Tris && !Spheres) ? (cur & ~kLeafBit) : L.tri_first;
      if constexpr (Tris) {
        for (uint32_t k = 0; k < L.tri_count; ++k) {
          const Tri4& p = bvh.tri_packs[first + k];
          alignas(16) float t[4], b1[4], b2[4];
          uint32_t m = intersect_tri4(p, ray, wr, ray.tmax, t, b1, b2);
          if constexpr (Stats)
            for (int lane = 0; lane < 4; ++lane) tests += p.prim[lane] != kNoHit;
          for (; m; m &= m - 1)
            if (p.prim[__builtin_ctz(m)] != kNoHit) { hit = true; goto done; }
        }
      }
      if constexpr (Spheres) {
        for (uint32_t k = 0; k < L.sph_count; ++k) {
          uint32_t s = bvh.sphere_order[L.sph_first + k];
          float t;
          if constexpr (Stats) ++tests;
          if (intersect_sphere(ray, scene.spheres.center(s), scene.spheres.r[s], t)) { hit = true; goto done; }
        }
      }
    }
    if (sp == 0) break;
    cur = st.ref[--sp];
  }
done:
  if constexpr (Stats) {
    c.nodes_visited += nodes;
    c.prim_tests += tests;
  }
  return hit;
}

/// The scene's ray queries with kernels chosen once from what the BVH holds.
class Accel {
 public:
  /// generic: always the triangle+sphere kernel (to measure what specialization saves).
  Accel(const Scene& scene, const Bvh4& bvh, bool generic = false) : scene_(&scene), bvh_(&bvh) {
    if (bvh.has_tris && !bvh.has_spheres && bvh.tri_packs.size() != bvh.leaves.size())
      throw std::logic_error("triangle-only BVH4 must hold one pack per leaf");
    const int kind = generic ? 3 : (bvh.has_tris ? 1 : 0) | (bvh.has_spheres ? 2 : 0);
    switch (kind) {
      case 1: closest_ = &closest_hit<true, false, true>; any_ = &any_hit<true, false, true>; break;
      case 2: closest_ = &closest_hit<false, true, true>; any_ = &any_hit<false, true, true>; break;
      default: closest_ = &closest_hit<true, true, true>; any_ = &any_hit<true, true, true>; break;
    }
  }
  Hit closest(const Ray& r, TraceCounters& c) const { return closest_(*bvh_, *scene_, r, c); }
  bool occluded(const Ray& r, TraceCounters& c) const { return any_(*bvh_, *scene_, r, c); }
  const char* kernel_name() const {
    return closest_ == &closest_hit<true, true, true> ? "bvh4 tri4+sphere" : bvh_->has_tris ? "bvh4 tri4" : "bvh4 sphere";
  }
  const Scene& scene() const { return *scene_; }
  const Bvh4& bvh() const { return *bvh_; }

 private:
  const Scene* scene_;
  const Bvh4* bvh_;
  Hit (*closest_)(const Bvh4&, const Scene&, const Ray&, TraceCounters&) = nullptr;
  bool (*any_)(const Bvh4&, const Scene&, const Ray&, TraceCounters&) = nullptr;
};

}  // namespace pt

#pragma once
// The single-ray walk: one ray through the tree, a step at a time, for the closest hit or any hit.
#include "accel/box_test.hpp"
#include "accel/child_order.hpp"
#include "accel/tri4_test.hpp"
#include "core/counters.hpp"

namespace pt {

/// Entry distances are rounded like exit distances; culling against the closest hit allows for it
/// with the same factor so that hits at equal t (shared edges) in another subtree are still found
/// (tie rule).
inline constexpr float kCullScale = kFarScale;

/// The leaf record every leaf of a triangle-only tree shares: one pack, no spheres.
inline constexpr LeafRecord kOnePackLeaf{0, 1, 0, 0};

struct TraversalStack {
  static constexpr int kSize = kStackEntries;
  ChildRef ref[kSize];
  float tnear[kSize];
};

/// One leaf against one ray; counts primitive tests. Closest hit (Any = false): updates best and
/// tmax, returns false. Any hit (Any = true): returns true at the first hit in [tmin, tmax].
template <bool Tris, bool Spheres, bool Any>
PT_FORCEINLINE bool leaf_test(const Bvh& bvh, const Scene& scene, ChildRef leaf, const Ray& ray, const WatertightRay& wr, float& tmax,
                              Hit& best, uint64_t& tests) {
  // Triangle-only trees hold each leaf in a run of lanes of one Tri4 pack, which the leaf's
  // reference addresses and delimits.
  constexpr bool kPackLeaf = Tris && !Spheres;
  const LeafRecord L = kPackLeaf ? kOnePackLeaf : bvh.leaf(leaf);
  const uint32_t first = kPackLeaf ? ref::pack(leaf) : L.first_pack;
  if constexpr (Tris) {
    for (uint32_t k = 0; k < L.tri_count; ++k) {
      const Tri4& p = bvh.pack(first + k * kPackUnits);
      alignas(16) float t[4], b1[4], b2[4];
      uint32_t m = intersect_tri4(p, ray, wr, tmax, t, b1, b2, kPackLeaf ? ref::lanes(leaf) : 0xfu);
      tests += kPackLeaf ? ref::prims(leaf) : p.prim_count();  // triangle-only: the count the reference carries
      for (; m; m &= m - 1) {
        const int lane = __builtin_ctz(m);
        if (!kPackLeaf && p.prim[lane] == kNoHit) continue;  // pack leaves' lanes all hold triangles
        if constexpr (Any) return true;
        if (closer(t[lane], p.prim[lane], best)) {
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
      ++tests;
      if (!intersect_sphere(rr, scene.spheres.center(s), scene.spheres.r[s], t)) continue;
      if constexpr (Any) return true;
      if (closer(t, PrimId::sphere(s).bits, best)) {
        best = Hit{t, PrimId::sphere(s).bits, 0.f, 0.f};
        tmax = t;
      }
    }
  }
  return false;
}

/// One ray's walk through the tree: what closest_hit, any_hit and the stream kernel keep per ray
/// (the stack of deferred children apart, in a TraversalStack).
struct RayWalk {
  const Ray* ray = nullptr;  ///< the caller's ray, which outlives the walk
  BoxRay br;
  WatertightRay wr;
  float tmax = 0.f;  ///< the closest hit's t so far (any hit: the ray's tmax)
  Hit best;
  ChildRef cur = kEmptyChild;
  int sp = 0;
  RayWalk() = default;
  RayWalk(const Ray& r, ChildRef root) : ray(&r), br(r), wr(r.d), tmax(r.tmax), cur(root) {}
};

/// One step of a walk: visits w.cur. At a node with hit children it goes on to the nearest (closest
/// hit: the others pushed farthest first with their entry distances; any hit: the others in lane
/// order, push_nearest_first) and starts loading it; at a leaf, or a node none of whose children is
/// hit, it tests the leaf and pops the next child (closest hit: the next still in front of the
/// closest hit). Returns true when the walk is over: stack empty, or (Any) a hit found, hit set.
/// PrefetchNext starts loading the node the walk goes on to: the stream kernel's next step for this
/// ray comes after the other rays' steps; a single ray loads it at once (there the prefetch only
/// costs instructions). Nearest = false: any-hit walks take the hit children in lane order instead
/// of nearest first (push_nearest_first).
template <bool Tris, bool Spheres, bool Any, bool PrefetchNext, bool Nearest = true>
PT_FORCEINLINE bool walk_step(const Bvh& bvh, const Scene& scene, RayWalk& w, TraversalStack& st, uint64_t& nodes, uint64_t& tests,
                              bool& hit) {
  constexpr bool kTrisOnly = Tris && !Spheres;
  if (!ref::is_leaf(w.cur)) {
    const WideNode& n = bvh.node(w.cur);
    ++nodes;
    vfloatN tn;
    const uint32_t mask = intersect_node(n, w.br, w.ray->tmin, w.tmax, tn);
    if (mask) {
      if (!(mask & (mask - 1)))
        w.cur = n.child[__builtin_ctz(mask)];  // one child: no ordering, no push
      else if constexpr (Any)
        w.cur = push_nearest_first<kTrisOnly, Nearest>(bvh, n, mask, tn, st.ref, w.sp);
      else
        w.cur = push_hit_children<kTrisOnly, !PrefetchNext>(bvh, n, mask, tn, st.ref, st.tnear, w.sp);
      if constexpr (PrefetchNext) prefetch_child<kTrisOnly>(bvh, w.cur);
      return false;
    }
  } else if (leaf_test<Tris, Spheres, Any>(bvh, scene, w.cur, *w.ray, w.wr, w.tmax, w.best, tests)) {
    return hit = true;
  }
  if constexpr (Any) {
    if (w.sp == 0) return true;
    w.cur = st.ref[--w.sp];
  } else {
    const float cull = w.tmax * kCullScale;
    do {
      if (w.sp == 0) return true;
      --w.sp;
    } while (st.tnear[w.sp] > cull);
    w.cur = st.ref[w.sp];
  }
  return false;
}

/// One ray's whole walk: the closest hit (Any = false) or whether any hit lies in [tmin, tmax].
template <bool Tris, bool Spheres, bool Any, bool Stats, bool Nearest = true>
PT_FORCEINLINE Hit walk_ray(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c, bool& hit) {
  hit = false;
  if (bvh.root == kEmptyChild) return Hit{};
  if (!ray_is_valid(ray)) {
    ++c.rejected_rays;
    return Hit{};
  }
  RayWalk w(ray, bvh.root);
  TraversalStack st;
  uint64_t nodes = 0, tests = 0;
  while (!walk_step<Tris, Spheres, Any, false, Nearest>(bvh, scene, w, st, nodes, tests, hit)) {}
  if constexpr (Stats) {
    c.nodes_visited += nodes;
    c.prim_tests += tests;
  }
  return w.best;
}

/// Closest hit. Tris/Spheres compile the primitive kinds the scene has; Stats counts node visits
/// and primitive tests into c.
template <bool Tris, bool Spheres, bool Stats>
Hit closest_hit(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool unused;
  return walk_ray<Tris, Spheres, false, Stats>(bvh, scene, ray, c, unused);
}

/// Any hit in [tmin, tmax] (shadow rays).
template <bool Tris, bool Spheres, bool Stats>
bool any_hit(const Bvh& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool hit;
  walk_ray<Tris, Spheres, true, Stats>(bvh, scene, ray, c, hit);
  return hit;
}

/// n rays one at a time (the incoherent-ray kernel of trees that streams do not pay for), with
/// trace_stream's signature so that Accel picks either by one pointer. Nearest: as walk_step's.
template <bool Tris, bool Spheres, bool Any, bool Nearest = true>
void trace_single(const Bvh& bvh, const Scene& scene, const Ray* rays, size_t n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  for (size_t i = 0; i < n; ++i) {
    bool hit;
    const Hit h = walk_ray<Tris, Spheres, Any, true, Nearest>(bvh, scene, rays[i], c, hit);
    if constexpr (Any)
      occluded[i] = hit;
    else
      hits[i] = h;
  }
}

}  // namespace pt

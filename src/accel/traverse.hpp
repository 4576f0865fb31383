#pragma once
// BVH4 traversal: one ray against four child boxes in SIMD, nearest child first, near/far planes
// by the ray's octant, the conservative slab test (Ize 2013, JCGT 2(2)); leaves test one ray
// against four triangles at once with the watertight test, bit-identical to intersect.hpp.
#include "accel/bvh4.hpp"
#include "accel/intersect.hpp"
#include "core/counters.hpp"
#include "core/rng.hpp"
#include "core/simd.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <stdexcept>

namespace pt {

/// Ize 2013's scale of far distances (DESIGN.md): 1 + 2 * gamma(3).
inline constexpr float kFarScale = 1.0f + 2.0f * gamma(3);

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
  alignas(16) float near_inv[4];  ///< -inv, inv the direction's reciprocal (safe_inverse)
  alignas(16) float far_inv[4];   ///< -inv * kFarInvScale
  alignas(16) uint32_t near_off[4];  ///< byte offset of the near planes' row in Node4::bounds, per axis (the far row: ^ 16)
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
    // 32 bytes per axis, plus 16 (the upper row) where the direction is negative: iv's sign bit
    // shifted down to bit 4 (iv is never -0 or NaN, so its sign bit is iv < 0).
    const vuint4 upper = (xsimd::bitwise_cast<vuint4>(iv) >> 27) & vuint4(16u);
    alignas(16) static constexpr uint32_t kAxisRow[4] = {0u, 32u, 64u, 96u};
    (upper + vuint4::load_aligned(kAxisRow)).store_aligned(near_off);
  }
};

/// Distances to the four child boxes; returns the mask of boxes the ray overlaps in [tmin, tmax].
/// tnear holds the entry distances of those boxes and +inf in the other lanes.
PT_FORCEINLINE uint32_t intersect_node(const Node4& n, const BoxRay& br, float tmin, float tmax, vfloat4& tnear) {
  const vfloat4 ox(br.org[0]), oy(br.org[1]), oz(br.org[2]);
  const vfloat4 nx(br.near_inv[0]), ny(br.near_inv[1]), nz(br.near_inv[2]);
  const vfloat4 fx(br.far_inv[0]), fy(br.far_inv[1]), fz(br.far_inv[2]);
  const vfloat4 qx(br.org_far[0]), qy(br.org_far[1]), qz(br.org_far[2]);
  const char* b = reinterpret_cast<const char*>(n.bounds);
  auto row = [b](uint32_t off) { return vfloat4::load_aligned(reinterpret_cast<const float*>(b + off)); };
  const vfloat4 tx0 = (ox - row(br.near_off[0])) * nx;
  const vfloat4 ty0 = (oy - row(br.near_off[1])) * ny;
  const vfloat4 tz0 = (oz - row(br.near_off[2])) * nz;
  const vfloat4 tx1 = (qx - row(br.near_off[0] ^ 16u)) * fx;
  const vfloat4 ty1 = (qy - row(br.near_off[1] ^ 16u)) * fy;
  const vfloat4 tz1 = (qz - row(br.near_off[2] ^ 16u)) * fz;
  const vfloat4 tn = xsimd::max(xsimd::max(tx0, ty0), xsimd::max(tz0, vfloat4(tmin)));
  const vfloat4 tfar = xsimd::min(xsimd::min(tx1, ty1), xsimd::min(tz1, vfloat4(tmax * kFarScale)));
  const vbool4 hit = tn <= tfar;
  tnear = xsimd::select(hit, tn, vfloat4(kInf));
  return lane_mask(hit);
}

/// Watertight test of one ray against a Tri4 pack: mask of hits in [tmin, tmax], with t and
/// barycentrics per lane. Lanes whose float edge function is exactly 0 are redone by the scalar
/// reference (its double fallback), so answers match intersect_triangle bit for bit.
PT_FORCEINLINE uint32_t intersect_tri4(const Tri4& p, const Ray& r, const WatertightRay& w, float tmax,
                               float* t_out, float* b1_out, float* b2_out) {  // 16-byte aligned arrays of 4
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
  const uint32_t redo = lane_mask(edge_zero);
  if (!(lane_mask(inside) | redo)) return 0;
  const vfloat4 det = U + V + W;
  const vfloat4 T = U * (sz * Az) + V * (sz * Bz) + W * (sz * Cz);
  const vfloat4 inv = vfloat4(1.f) / det;
  const vfloat4 t = T * inv;
  const vbool4 ok = inside & (det != zero) & (t >= vfloat4(r.tmin)) & (t <= vfloat4(tmax));
  t.store_aligned(t_out);
  (V * inv).store_aligned(b1_out);
  (W * inv).store_aligned(b2_out);
  uint32_t mask = lane_mask(ok & (!edge_zero));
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

/// Starts loading a child's first cache lines (node, or the leaf's pack in triangle-only trees).
template <bool TrisOnly>
PT_FORCEINLINE void prefetch_child(const Bvh4& bvh, ChildRef c) {
  if (!(c & kLeafBit)) {
    const char* p = reinterpret_cast<const char*>(&bvh.node(c));
    __builtin_prefetch(p);
    __builtin_prefetch(p + 64);
  } else if constexpr (TrisOnly) {
    const char* p = reinterpret_cast<const char*>(&bvh.pack(leaf_pack(c)));
    __builtin_prefetch(p);
    __builtin_prefetch(p + 64);
    __builtin_prefetch(p + 128);
  }
}

/// Pushes the children whose boxes the ray overlaps (mask, two or more) onto a stack, farthest
/// first, and returns the nearest; ties go to the lower lane. Two or three hit children (the common
/// cases) are ordered by one or three compare-exchanges of adjacent entries (a bubble sort, so ties
/// keep lane order); four by a branch-free 5-exchange network on keys (entry distance bits, lane)
/// (entry distances are >= tmin >= 0, so their bits order like the floats; only the order, never a
/// hit, depends on that). The pushed children start loading (prefetch_child): they are visited
/// later. Measured against the network for every count (trace_rays, RAYS.md diffuse sets, 1
/// thread, median of 5, outputs and counters identical): maxplanck +11%, CBbunny +8%, building +6%.
template <bool TrisOnly>
PT_FORCEINLINE ChildRef push_hit_children(const Bvh4& bvh, const Node4& n, uint32_t mask, const vfloat4& tn, ChildRef* ref_stack,
                                          float* dist_stack, int& sp) {
  alignas(16) float df[4];
  tn.store_aligned(df);
  auto push = [&](int lane) {
    ref_stack[sp] = n.child[lane];
    dist_stack[sp] = df[lane];
    prefetch_child<TrisOnly>(bvh, ref_stack[sp++]);
  };
  const int cnt = __builtin_popcount(mask);
  if (cnt <= 3) {
    int l0 = __builtin_ctz(mask), l1 = __builtin_ctz(mask & (mask - 1)), l2 = 31 - __builtin_clz(mask);
    auto ex = [&](int& x, int& y) {  // x < y in lane order on entry
      const bool sw = df[y] < df[x];
      const int lo = sw ? y : x, hi = sw ? x : y;
      x = lo;
      y = hi;
    };
    ex(l0, l1);
    if (cnt == 3) {
      ex(l1, l2);
      ex(l0, l1);
      push(l2);
    }
    push(l1);
    return n.child[l0];
  }
  uint32_t d[4];
  std::memcpy(d, df, sizeof d);
  uint64_t k[4];
  for (int i = 0; i < 4; ++i) k[i] = uint64_t(d[i]) << 32 | uint32_t(i);
  auto cx = [&](int a, int b) {
    const uint64_t lo = std::min(k[a], k[b]), hi = std::max(k[a], k[b]);
    k[a] = lo;
    k[b] = hi;
  };
  cx(0, 1); cx(2, 3); cx(0, 2); cx(1, 3); cx(1, 2);
  for (int j = 3; j >= 1; --j) push(int(k[j] & 3u));
  return n.child[k[0] & 3u];
}

/// Pushes the children whose boxes the ray overlaps (mask, two or more) in lane order and returns
/// the nearest, which is taken out of that order. Cheaper than push_hit_children's full ordering
/// and faster for any-hit queries (measured with trace_rays on the RAYS.md shadow sets: building
/// +14%, maxplanck +8%, CBbunny even): the nearest subtree holds the likely occluder, and the order of
/// the rest matters less than the work of sorting them.
template <bool TrisOnly>
PT_FORCEINLINE ChildRef push_nearest_first(const Bvh4& bvh, const Node4& n, uint32_t mask, const vfloat4& tn, ChildRef* ref_stack,
                                           int& sp) {
  const int first = __builtin_ctz(min_lanes(tn) & mask);  // tn is +inf in missed lanes; ties: the lower lane
  for (uint32_t m = mask & ~(1u << first); m; m &= m - 1) {
    const int i = __builtin_ctz(m);
    ref_stack[sp] = n.child[i];
    prefetch_child<TrisOnly>(bvh, ref_stack[sp++]);
  }
  return n.child[first];
}

/// Entry distances are rounded like exit distances; culling against the closest hit allows for it
/// with the same factor so that hits at equal t (shared edges) in another subtree are still found
/// (tie rule).
inline constexpr float kCullScale = kFarScale;

/// The leaf record every leaf of a triangle-only tree shares: one pack, no spheres.
inline constexpr LeafRecord kOnePackLeaf{0, 1, 0, 0};

struct TraversalStack {
  static constexpr int kSize = 256;
  ChildRef ref[kSize];
  float tnear[kSize];
};

/// One leaf against one ray; counts primitive tests. Closest hit (Any = false): updates best and
/// tmax, returns false. Any hit (Any = true): returns true at the first hit in [tmin, tmax].
template <bool Tris, bool Spheres, bool Any>
PT_FORCEINLINE bool leaf_test(const Bvh4& bvh, const Scene& scene, ChildRef leaf, const Ray& ray, const WatertightRay& wr,
                              float& tmax, Hit& best, uint64_t& tests) {
  // Triangle-only trees hold one Tri4 pack per leaf, which the leaf's reference addresses.
  const LeafRecord& L = (Tris && !Spheres) ? kOnePackLeaf : bvh.leaf(leaf);
  const uint32_t first = (Tris && !Spheres) ? leaf_pack(leaf) : L.tri_first;
  if constexpr (Tris) {
    for (uint32_t k = 0; k < L.tri_count; ++k) {
      const Tri4& p = bvh.pack(first + k * kPackUnits);
      alignas(16) float t[4], b1[4], b2[4];
      uint32_t m = intersect_tri4(p, ray, wr, tmax, t, b1, b2);
      tests += (Tris && !Spheres) ? leaf_prims(leaf) : p.prim_count();  // triangle-only: the count the reference carries
      for (; m; m &= m - 1) {
        const int lane = __builtin_ctz(m);
        if (p.prim[lane] == kNoHit) continue;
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
      if (closer(t, s | kSphereBit, best)) {
        best = Hit{t, s | kSphereBit, 0.f, 0.f};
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
/// ray comes after the other rays' steps; a single ray loads it at once (the prefetch only cost
/// instructions there: 1.03x the rate without it, building shadow rays).
template <bool Tris, bool Spheres, bool Any, bool PrefetchNext>
PT_FORCEINLINE bool walk_step(const Bvh4& bvh, const Scene& scene, RayWalk& w, TraversalStack& st, uint64_t& nodes,
                              uint64_t& tests, bool& hit) {
  constexpr bool kTrisOnly = Tris && !Spheres;
  if (!(w.cur & kLeafBit)) {
    const Node4& n = bvh.node(w.cur);
    ++nodes;
    vfloat4 tn;
    const uint32_t mask = intersect_node(n, w.br, w.ray->tmin, w.tmax, tn);
    if (mask) {
      if (!(mask & (mask - 1))) w.cur = n.child[__builtin_ctz(mask)];  // one child: no ordering, no push
      else if constexpr (Any) w.cur = push_nearest_first<kTrisOnly>(bvh, n, mask, tn, st.ref, w.sp);
      else w.cur = push_hit_children<kTrisOnly>(bvh, n, mask, tn, st.ref, st.tnear, w.sp);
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
template <bool Tris, bool Spheres, bool Any, bool Stats>
PT_FORCEINLINE Hit walk_ray(const Bvh4& bvh, const Scene& scene, const Ray& ray, TraceCounters& c, bool& hit) {
  hit = false;
  if (bvh.root == kEmptyChild) return Hit{};
  if (!ray_is_valid(ray)) {
    ++c.rejected_rays;
    return Hit{};
  }
  RayWalk w(ray, bvh.root);
  TraversalStack st;
  uint64_t nodes = 0, tests = 0;
  while (!walk_step<Tris, Spheres, Any, false>(bvh, scene, w, st, nodes, tests, hit)) {
  }
  if constexpr (Stats) {
    c.nodes_visited += nodes;
    c.prim_tests += tests;
  }
  return w.best;
}

/// Closest hit. Tris/Spheres compile the primitive kinds the scene has; Stats counts node visits
/// and primitive tests into c.
template <bool Tris, bool Spheres, bool Stats>
Hit closest_hit(const Bvh4& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool unused;
  return walk_ray<Tris, Spheres, false, Stats>(bvh, scene, ray, c, unused);
}

/// Any hit in [tmin, tmax] (shadow rays).
template <bool Tris, bool Spheres, bool Stats>
bool any_hit(const Bvh4& bvh, const Scene& scene, const Ray& ray, TraceCounters& c) {
  bool hit;
  walk_ray<Tris, Spheres, true, Stats>(bvh, scene, ray, c, hit);
  return hit;
}

/// n rays one at a time (the incoherent-ray kernel of trees that streams do not pay for), with
/// trace_stream's signature so that Accel picks either by one pointer.
template <bool Tris, bool Spheres, bool Any>
void trace_single(const Bvh4& bvh, const Scene& scene, const Ray* rays, size_t n, Hit* hits, uint8_t* occluded,
                  TraceCounters& c) {
  for (size_t i = 0; i < n; ++i) {
    bool hit;
    const Hit h = walk_ray<Tris, Spheres, Any, true>(bvh, scene, rays[i], c, hit);
    if constexpr (Any) occluded[i] = hit;
    else hits[i] = h;
  }
}

/// Streams of incoherent rays (bounce and shadow rays): L rays walk the tree at once, one step
/// (walk_step) each in turn, so that while one ray waits for its next node to arrive from memory
/// the others compute (interleaved traversal; the latency-hiding idea of group prefetching / AMAC,
/// Kocberber et al. 2015, VLDB 9(4)). Each ray takes closest_hit's / any_hit's steps, so the
/// answers and counters are theirs; only the interleaving differs.
template <bool Tris, bool Spheres, bool Any, int L>
void trace_stream(const Bvh4& bvh, const Scene& scene, const Ray* rays, size_t n, Hit* hits, uint8_t* occluded,
                  TraceCounters& c) {
  auto finish = [&](size_t i, bool occ, const Hit& h) {
    if constexpr (Any) occluded[i] = occ;
    else hits[i] = h;
  };
  if (bvh.root == kEmptyChild) {
    for (size_t i = 0; i < n; ++i) finish(i, false, Hit{});
    return;
  }
  RayWalk walk[L];
  size_t index[L];
  bool live[L];
  TraversalStack stack[L];  // apart from the walks: their hot fields share cache lines
  size_t next = 0;
  uint64_t nodes = 0, tests = 0;
  // Starts slot k on the stream's next valid ray; false when the stream is exhausted.
  auto start = [&](int k) {
    for (; next < n; ++next) {
      if (!ray_is_valid(rays[next])) {
        ++c.rejected_rays;
        finish(next, false, Hit{});
        continue;
      }
      walk[k] = RayWalk(rays[next], bvh.root);
      index[k] = next++;
      return true;
    }
    return false;
  };
  int nlive = 0;
  for (int k = 0; k < L; ++k) nlive += (live[k] = start(k));
  while (nlive > 0) {
    for (int k = 0; k < L; ++k) {
      bool hit = false;
      if (!live[k] || !walk_step<Tris, Spheres, Any, true>(bvh, scene, walk[k], stack[k], nodes, tests, hit)) continue;
      finish(index[k], hit, walk[k].best);
      if (!(live[k] = start(k))) --nlive;
    }
  }
  c.nodes_visited += nodes;
  c.prim_tests += tests;
}

/// Coherent packets (camera rays, shadow rays toward one light): K groups of 4 rays walk the tree
/// together. At a node, each child box is tested against 4 rays per SIMD instruction (the rays'
/// lanes, not the boxes', so one node fetch and one ordering serve the whole packet); a child is
/// visited with the rays whose box test passed, and leaves run the single-ray test for each of
/// them. Per ray the box test is the single-ray one, so every ray gets the answer closest_hit /
/// any_hit gives it (up to near-ties at sliver triangles, whose order-dependence tests/test_bvh.cpp
/// bounds).
template <int K>
struct PacketStack {
  static constexpr int kSize = 256;
  ChildRef ref[kSize];
  uint32_t mask[kSize];
  alignas(16) float tnear[kSize][4 * K];
};

template <bool Tris, bool Spheres, bool Any, int K>
void trace_packet(const Bvh4& bvh, const Scene& scene, const Ray* rays, int n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  constexpr int N = 4 * K;
  alignas(16) float ox[N], oy[N], oz[N], ix[N], iy[N], iz[N], tmin[N], tmax[N];
  WatertightRay wr[N];
  Hit best[N];
  uint32_t alive = 0;
  bool flat = false;  // a ray with a zero direction component: its far planes need BoxRay::org_far
  for (int l = 0; l < N; ++l) {
    const Ray& r = rays[l < n ? l : 0];
    vbool4 fl;
    alignas(16) float iv[4];
    BoxRay::safe_inverse(vfloat4::load_unaligned(&r.d.x), fl).store_aligned(iv);
    flat |= l < n && (lane_mask(fl) & 7u);
    ox[l] = r.o.x; oy[l] = r.o.y; oz[l] = r.o.z;
    ix[l] = iv[0]; iy[l] = iv[1]; iz[l] = iv[2];
    tmin[l] = r.tmin;
    tmax[l] = r.tmax;
    wr[l] = WatertightRay(r.d);
    if (l < n && ray_is_valid(r)) alive |= 1u << l;
  }
  // Packets share near/far planes: one octant for all their rays (coherent rays); a packet whose
  // rays point into different octants, or that holds a ray with a zero direction component (whose
  // far planes are measured from BoxRay::org_far), is traced ray by ray.
  auto ray_by_ray = [&] {
    for (int l = 0; l < n; ++l) {
      if constexpr (Any) occluded[l] = any_hit<Tris, Spheres, true>(bvh, scene, rays[l], c);
      else hits[l] = closest_hit<Tris, Spheres, true>(bvh, scene, rays[l], c);
    }
  };
  if (flat) {
    ray_by_ray();
    return;
  }
  int near_idx[3], far_idx[3];
  if (alive) {
    const int leader = __builtin_ctz(alive);
    const float* inv[3] = {ix, iy, iz};
    for (int a = 0; a < 3; ++a) {
      const bool neg = inv[a][leader] < 0.f;
      near_idx[a] = 2 * a + neg;
      far_idx[a] = 2 * a + 1 - neg;
      for (uint32_t m = alive; m; m &= m - 1)
        if ((inv[a][__builtin_ctz(m)] < 0.f) != neg) {
          ray_by_ray();
          return;
        }
    }
  }
  if (bvh.root != kEmptyChild) c.rejected_rays += uint64_t(n - __builtin_popcount(alive));
  uint64_t nodes = 0, tests = 0;
  if (bvh.root != kEmptyChild && alive) {
    PacketStack<K> st;
    int sp = 0;
    ChildRef cur = bvh.root;
    uint32_t cur_mask = alive;
    while (true) {
      if (!(cur & kLeafBit)) {
        const Node4& nd = bvh.node(cur);
        nodes += uint64_t(__builtin_popcount(cur_mask));
        ChildRef cref[4];
        uint32_t cmask[4];
        float cdist[4];
        alignas(16) float ctn[4][N];
        int k = 0;
        for (int i = 0; i < 4; ++i) {
          if (nd.child[i] == kEmptyChild) continue;
          const vfloat4 nx(nd.bounds[near_idx[0]][i]), fx(nd.bounds[far_idx[0]][i]), ny(nd.bounds[near_idx[1]][i]),
              fy(nd.bounds[far_idx[1]][i]), nz(nd.bounds[near_idx[2]][i]), fz(nd.bounds[far_idx[2]][i]);
          uint32_t m = 0;
          for (int g = 0; g < K; ++g) {
            const uint32_t gmask = cur_mask >> (4 * g) & 0xfu;
            if (!gmask) continue;
            const vfloat4 gox = vfloat4::load_aligned(ox + 4 * g), goy = vfloat4::load_aligned(oy + 4 * g),
                          goz = vfloat4::load_aligned(oz + 4 * g);
            const vfloat4 gix = vfloat4::load_aligned(ix + 4 * g), giy = vfloat4::load_aligned(iy + 4 * g),
                          giz = vfloat4::load_aligned(iz + 4 * g);
            const vfloat4 tn = xsimd::max(xsimd::max((nx - gox) * gix, (ny - goy) * giy),
                                          xsimd::max((nz - goz) * giz, vfloat4::load_aligned(tmin + 4 * g)));
            const vfloat4 tf = xsimd::min(xsimd::min((fx - gox) * gix, (fy - goy) * giy),
                                          xsimd::min((fz - goz) * giz, vfloat4::load_aligned(tmax + 4 * g))) *
                               vfloat4(kFarScale);
            m |= (lane_mask(tn <= tf) & gmask) << (4 * g);
            tn.store_aligned(ctn[k] + 4 * g);
          }
          if (!m) continue;
          // Order by the entry distance of the first ray that hits the child.
          cref[k] = nd.child[i];
          cmask[k] = m;
          cdist[k] = ctn[k][__builtin_ctz(m)];
          ++k;
        }
        if (k) {
          // Children nearest first: push the far ones, the farthest first.
          int order[4] = {0, 1, 2, 3};
          for (int a = 1; a < k; ++a)
            for (int b = a; b > 0 && cdist[order[b - 1]] > cdist[order[b]]; --b) std::swap(order[b - 1], order[b]);
          for (int a = k - 1; a >= 1; --a) {
            const int ci = order[a];
            st.ref[sp] = cref[ci];
            st.mask[sp] = cmask[ci];
            std::memcpy(st.tnear[sp], ctn[ci], sizeof(float) * N);
            ++sp;
          }
          cur = cref[order[0]];
          cur_mask = cmask[order[0]];
          continue;
        }
      } else {
        for (uint32_t m = cur_mask; m; m &= m - 1) {
          const int l = __builtin_ctz(m);
          const Ray& r = rays[l];
          if (leaf_test<Tris, Spheres, Any>(bvh, scene, cur, r, wr[l], tmax[l], best[l], tests)) alive &= ~(1u << l);
        }
        if (Any && !alive) break;
      }
      // Pop the next entry with a ray still in front of its closest hit (any-hit: still unoccluded).
      bool found = false;
      while (sp > 0) {
        --sp;
        uint32_t m = st.mask[sp] & alive;
        if constexpr (!Any) {
          uint32_t keep = 0;
          for (int g = 0; g < K; ++g) {
            if (!(m >> (4 * g) & 0xfu)) continue;
            const vbool4 in_front = vfloat4::load_aligned(st.tnear[sp] + 4 * g) <= vfloat4::load_aligned(tmax + 4 * g) * vfloat4(kCullScale);
            keep |= lane_mask(in_front) << (4 * g);
          }
          m &= keep;
        }
        if (m) {
          cur = st.ref[sp];
          cur_mask = m;
          found = true;
          break;
        }
      }
      if (!found) break;
    }
  }
  c.nodes_visited += nodes;
  c.prim_tests += tests;
  for (int l = 0; l < n; ++l) {
    if constexpr (Any) occluded[l] = ((alive >> l & 1u) == 0) && ray_is_valid(rays[l]);
    else hits[l] = best[l];
  }
}

/// Picks, for one kind of query, the faster of two kernels that give every ray the same answer, by
/// timing the calls themselves (online autotuning, as FFTW's planner measures its candidates): each
/// call runs one of the two, by a hash of the call's number (so that neither a thread nor a
/// periodic pattern of calls favours one), until each has traced kTrialRays rays after a warm-up
/// of kWarmupCalls calls; then the one with less time per ray serves kServeRays rays, and a new
/// trial starts (the rays' mix changes during a render). Kernel 0 is the default: kernel 1 is
/// chosen only when it takes under 1 - kMargin of kernel 0's time per ray, so that near ties, where
/// timing noise decides, keep the default (a building render, whose two kernels are 2.5% apart, took
/// 1.015x the loop's time tuned without the margin, 1.009x with it). Only the speed depends on the
/// timing: both kernels give the same answers and count the same work, so images and counters do not.
class KernelTuner {
 public:
  static constexpr uint64_t kWarmupCalls = 8, kTrialRays = uint64_t(1) << 15, kServeRays = uint64_t(1) << 23;
  static constexpr double kMargin = 0.02;
  enum class Phase { warmup, trial, serve };
  /// The kernel (0 or 1) for the next call, and the phase it runs in.
  int pick(Phase& phase) const {
    const int c = choice_.load(std::memory_order_acquire);
    if (c >= 0) {
      phase = Phase::serve;
      return c;
    }
    const uint64_t n = calls_.fetch_add(1, std::memory_order_relaxed);
    phase = n < kWarmupCalls ? Phase::warmup : Phase::trial;
    return int(mix64(n + 0x9e3779b97f4a7c15ull) & 1u);
  }
  /// What a call of kernel k in phase took: rays and nanoseconds.
  void report(int k, Phase phase, uint64_t rays, uint64_t ns) const {
    if (phase == Phase::warmup) return;
    if (phase == Phase::serve) {
      if (served_.fetch_add(rays, std::memory_order_relaxed) + rays >= kServeRays) retune();
      return;
    }
    ns_[k].fetch_add(ns, std::memory_order_relaxed);
    const uint64_t mine = rays_[k].fetch_add(rays, std::memory_order_relaxed) + rays;
    if (mine < kTrialRays || rays_[k ^ 1].load(std::memory_order_relaxed) < kTrialRays) return;
    std::lock_guard<std::mutex> lock(m_);
    if (choice_.load(std::memory_order_relaxed) >= 0) return;
    // Time per ray: ns1 / rays1 < (1 - kMargin) ns0 / rays0.
    const double t0 = double(ns_[0].load()) * double(rays_[1].load()), t1 = double(ns_[1].load()) * double(rays_[0].load());
    served_.store(0, std::memory_order_relaxed);
    choice_.store(t1 < (1.0 - kMargin) * t0 ? 1 : 0, std::memory_order_release);
  }
  /// Forgets the choice: the next calls measure again.
  void retune() const {
    std::lock_guard<std::mutex> lock(m_);
    for (int k = 0; k < 2; ++k) {
      ns_[k].store(0, std::memory_order_relaxed);
      rays_[k].store(0, std::memory_order_relaxed);
    }
    calls_.store(0, std::memory_order_relaxed);
    served_.store(0, std::memory_order_relaxed);
    choice_.store(-1, std::memory_order_release);
  }
  /// The kernel chosen (0 or 1), or -1 while measuring.
  int choice() const { return choice_.load(std::memory_order_acquire); }

 private:
  mutable std::mutex m_;
  mutable std::atomic<int> choice_{-1};
  mutable std::atomic<uint64_t> calls_{0}, served_{0};
  mutable std::atomic<uint64_t> ns_[2] = {{0}, {0}}, rays_[2] = {{0}, {0}};
};

/// The scene's ray queries with kernels chosen once from what the BVH holds.
class Accel {
 public:
  /// generic: always the triangle+sphere kernel (to measure what specialization saves).
  Accel(const Scene& scene, const Bvh4& bvh, bool generic = false) : scene_(&scene), bvh_(&bvh) {
    if (bvh.has_tris && !bvh.has_spheres && bvh.tri_packs().size() != bvh.leaves.size())
      throw std::logic_error("triangle-only BVH4 must hold one pack per leaf");
    // Kernels compiled for the one primitive kind a tree holds; both kinds otherwise (and generic).
    if (!generic && bvh.has_tris && !bvh.has_spheres) bind<true, false>();
    else if (!generic && bvh.has_spheres && !bvh.has_tris) bind<false, true>();
    else bind<true, true>();
    rule_streams_ = bvh.stats.bytes() > kStreamTreeBytes;
  }
  /// Rays per packet: groups of 4 lanes.
  static constexpr int kPacketGroups = 4;
  static constexpr int kPacketRays = 4 * kPacketGroups;
  /// Rays in flight per thread in the stream kernels.
  static constexpr int kStreamSlots = 16;
  /// How closest_many / occluded_many trace incoherent rays: one at a time (off), as streams (on),
  /// by the tree-size rule (rule, the default: streams when the tree exceeds kStreamTreeBytes), or
  /// tuned: whichever of the two measures faster on the calls at hand (KernelTuner, one per kind of
  /// query; one ray at a time is its default, streams its kernel 1), which makes the code that runs
  /// depend on timing noise. Streams hide memory latency and win where each ray's nodes miss the
  /// caches (large trees, rays in random order: perf/README.md); one ray at a time wins where
  /// consecutive rays share their nodes (a render's tile) or walks are short.
  enum class StreamMode { rule, tuned, off, on };
  /// The rule's threshold: trees of CBbunny (2.2 MB), building (3.5 MB) and maxplanck (4.0 MB) render
  /// faster one ray at a time, a 1M-triangle mesh (80 MB) with streams (perf/README.md).
  static constexpr size_t kStreamTreeBytes = size_t(4) << 20;
  /// n coherent rays (neighbouring camera rays, shadow rays toward one light) in packets of
  /// kPacketRays; the same answers as closest() / occluded() ray by ray.
  void closest_packet(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    for (size_t i = 0; i < n; i += kPacketRays)
      closest_packet_(*bvh_, *scene_, r + i, int(std::min<size_t>(kPacketRays, n - i)), out + i, nullptr, c);
  }
  void occluded_packet(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    for (size_t i = 0; i < n; i += kPacketRays)
      any_packet_(*bvh_, *scene_, r + i, int(std::min<size_t>(kPacketRays, n - i)), nullptr, out + i, c);
  }
  /// n incoherent rays (bounce, shadow) traced kStreamSlots at a time, interleaved (trace_stream);
  /// the same answers as closest() / occluded() ray by ray.
  void closest_stream(const Ray* r, size_t n, Hit* out, TraceCounters& c) const { closest_stream_(*bvh_, *scene_, r, n, out, nullptr, c); }
  void occluded_stream(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const { any_stream_(*bvh_, *scene_, r, n, nullptr, out, c); }
  /// n incoherent rays with the kernel of the stream mode (streams or one ray at a time).
  void closest_many(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    many(closest_tuner_, closest_single_, closest_stream_, r, n, out, nullptr, c);
  }
  void occluded_many(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    many(any_tuner_, any_single_, any_stream_, r, n, nullptr, out, c);
  }
  StreamMode stream_mode() const { return mode_; }
  void set_stream_mode(StreamMode m) { mode_ = m; }
  void set_streams(bool on) { mode_ = on ? StreamMode::on : StreamMode::off; }
  /// Whether the rule picks streams for this tree.
  bool rule_streams() const { return rule_streams_; }
  /// Starts the tuners' measurement afresh.
  void retune() const {
    closest_tuner_.retune();
    any_tuner_.retune();
  }
  /// The kernel closest_many (any = false) or occluded_many uses now: "streams", "loop", by the rule
  /// "rule: streams", "rule: loop", or tuned "tuned: streams", "tuned: loop", "tuning".
  const char* incoherent_kernel(bool any) const {
    switch (mode_) {
      case StreamMode::on: return "streams";
      case StreamMode::off: return "loop";
      case StreamMode::rule: return rule_streams_ ? "rule: streams" : "rule: loop";
      case StreamMode::tuned: break;
    }
    const int k = (any ? any_tuner_ : closest_tuner_).choice();
    return k < 0 ? "tuning" : k == 1 ? "tuned: streams" : "tuned: loop";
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
  StreamMode mode_ = StreamMode::rule;
  bool rule_streams_ = false;
  KernelTuner closest_tuner_, any_tuner_;
  Hit (*closest_)(const Bvh4&, const Scene&, const Ray&, TraceCounters&) = nullptr;
  bool (*any_)(const Bvh4&, const Scene&, const Ray&, TraceCounters&) = nullptr;
  using PacketFn = void (*)(const Bvh4&, const Scene&, const Ray*, int, Hit*, uint8_t*, TraceCounters&);
  PacketFn closest_packet_ = nullptr, any_packet_ = nullptr;
  using StreamFn = void (*)(const Bvh4&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);
  StreamFn closest_stream_ = nullptr, any_stream_ = nullptr, closest_single_ = nullptr, any_single_ = nullptr;
  template <class F>
  void many(const KernelTuner& tuner, F single, F stream, const Ray* r, size_t n, Hit* hits, uint8_t* occ, TraceCounters& c) const {
    if (mode_ != StreamMode::tuned) {
      const bool streams = mode_ == StreamMode::on || (mode_ == StreamMode::rule && rule_streams_);
      (streams ? stream : single)(*bvh_, *scene_, r, n, hits, occ, c);
      return;
    }
    KernelTuner::Phase phase;
    const int k = tuner.pick(phase);
    const auto t0 = std::chrono::steady_clock::now();
    (k == 1 ? stream : single)(*bvh_, *scene_, r, n, hits, occ, c);
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    tuner.report(k, phase, n, uint64_t(std::max<int64_t>(0, ns)));
  }
  template <bool Tris, bool Spheres>
  void bind() {
    closest_ = &closest_hit<Tris, Spheres, true>;
    any_ = &any_hit<Tris, Spheres, true>;
    closest_packet_ = &trace_packet<Tris, Spheres, false, kPacketGroups>;
    any_packet_ = &trace_packet<Tris, Spheres, true, kPacketGroups>;
    closest_stream_ = &trace_stream<Tris, Spheres, false, kStreamSlots>;
    any_stream_ = &trace_stream<Tris, Spheres, true, kStreamSlots>;
    closest_single_ = &trace_single<Tris, Spheres, false>;
    any_single_ = &trace_single<Tris, Spheres, true>;
  }
};

}  // namespace pt

#pragma once
// The order in which a walk visits a node's hit children: nearest first, the others pushed on
// the stack (sorted for closest hit, in lane order for any hit), and prefetched.
#include "accel/bvh.hpp"
#include "core/simd.hpp"

#include <cstring>
#include <algorithm>

namespace pt {

/// Starts loading a child's first cache lines (node, or the leaf's pack in triangle-only trees).
template <bool TrisOnly>
PT_FORCEINLINE void prefetch_child(const Bvh& bvh, ChildRef c) {
  if (!ref::is_leaf(c)) {
    const char* p = reinterpret_cast<const char*>(&bvh.node(c));
    for (size_t off = 0; off < sizeof(WideNode); off += 64) __builtin_prefetch(p + off);
  } else if constexpr (TrisOnly) {
    const char* p = reinterpret_cast<const char*>(&bvh.pack(ref::pack(c)));
    __builtin_prefetch(p);
    __builtin_prefetch(p + 64);
    __builtin_prefetch(p + 128);
  }
}

/// Starts loading every hit child (mask) at once, the one the walk goes on to included, before the
/// order is known: the ordering is on a single closest-hit walk's dependent chain, and the next
/// child's lines are the ones it waits for (perf/README.md). A stream's slots hide that wait
/// behind the other rays' steps: they prefetch the pushed children only, and the next one after
/// the order (walk_step's PrefetchNext). Any-hit walks measured slower with it in bench_traverse.
template <bool TrisOnly>
PT_FORCEINLINE void prefetch_hit_children(const Bvh& bvh, const WideNode& n, uint32_t mask) {
  for (uint32_t m = mask; m; m &= m - 1) prefetch_child<TrisOnly>(bvh, n.child[__builtin_ctz(m)]);
}

/// Pushes the children whose boxes the ray overlaps (mask, two or more) onto a stack with their
/// entry distances and returns the nearest; ties go to the lower lane. Two or three hit children (the common
/// cases) are pushed farthest first, ordered by one or three compare-exchanges of adjacent entries
/// (a bubble sort, so ties keep lane order); of four or more, the nearest goes first and the others are pushed in lane
/// order. EarlyPrefetch: every hit child starts loading first (prefetch_hit_children); otherwise
/// the pushed ones as they are pushed (prefetch_child).
template <bool TrisOnly, bool EarlyPrefetch>
PT_FORCEINLINE ChildRef push_hit_children(const Bvh& bvh, const WideNode& n, uint32_t mask, const vfloatN& tn, ChildRef* ref_stack,
                                          float* dist_stack, int& sp) {
  if constexpr (EarlyPrefetch) prefetch_hit_children<TrisOnly>(bvh, n, mask);
  alignas(32) float df[kNodeWidth];
  tn.store_aligned(df);
  auto push = [&](int lane) {
    PT_DEBUG_ASSERT(sp < kStackEntries);
    ref_stack[sp] = n.child[lane];
    if constexpr (EarlyPrefetch) {
      dist_stack[sp++] = df[lane];
    } else {
      dist_stack[sp] = df[lane];
      prefetch_child<TrisOnly>(bvh, ref_stack[sp++]);
    }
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
  // Four or more (of up to 8): the nearest first, the rest in lane order with their distances
  // (sorting them cost more than the culling it helps: perf/README.md).
  const int first = __builtin_ctz(min_lanes(tn) & mask);  // tn is +inf in missed lanes; ties: the lower lane
  for (uint32_t m = mask & ~(1u << first); m; m &= m - 1) push(__builtin_ctz(m));
  return n.child[first];
}
/// Pushes the children whose boxes the ray overlaps (mask, two or more) in lane order and returns
/// the nearest, which is taken out of that order. Cheaper than push_hit_children's full ordering
/// and faster for any-hit queries (perf/README.md): the nearest subtree holds the likely occluder,
/// and the order of the rest matters less than the work of sorting them. Nearest = false returns
/// the first in lane order instead: no horizontal minimum on the walk's dependent chain, for
/// calls of rays that mostly pass unoccluded (Accel's order probe).
template <bool TrisOnly, bool Nearest = true>
PT_FORCEINLINE ChildRef push_nearest_first(const Bvh& bvh, const WideNode& n, uint32_t mask, const vfloatN& tn, ChildRef* ref_stack,
                                           int& sp) {
  int first;
  if constexpr (Nearest)
    first = __builtin_ctz(min_lanes(tn) & mask);  // tn is +inf in missed lanes; ties: the lower lane
  else
    first = __builtin_ctz(mask);
  for (uint32_t m = mask & ~(1u << first); m; m &= m - 1) {
    const int i = __builtin_ctz(m);
    PT_DEBUG_ASSERT(sp < kStackEntries);
    ref_stack[sp] = n.child[i];
    prefetch_child<TrisOnly>(bvh, ref_stack[sp++]);
  }
  return n.child[first];
}

}  // namespace pt

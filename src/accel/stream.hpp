#pragma once
// Streams: L incoherent rays interleaved through the tree, one walk step each in turn.
#include "accel/walk.hpp"

namespace pt {

/// Streams of incoherent rays (bounce and shadow rays): L rays walk the tree at once, one step
/// (walk_step) each in turn, so that while one ray waits for its next node to arrive from memory
/// the others compute (interleaved traversal; the latency-hiding idea of group prefetching / AMAC,
/// Kocberber et al. 2015, VLDB 9(4)). Each ray takes closest_hit's / any_hit's steps, so the
/// answers and counters are theirs; only the interleaving differs.
template <bool Tris, bool Spheres, bool Any, int L>
void trace_stream(const Bvh& bvh, const Scene& scene, const Ray* rays, size_t n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  auto finish = [&](size_t i, bool occ, const Hit& h) {
    if constexpr (Any)
      occluded[i] = occ;
    else
      hits[i] = h;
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

}  // namespace pt

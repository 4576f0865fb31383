#pragma once
// Packets: groups of coherent rays walk the tree together, one node fetch for all of them.
#include "accel/walk.hpp"

namespace pt {

/// Coherent packets (camera rays, shadow rays toward one light): K groups of 4 rays walk the tree
/// together. At a node, each child box is tested against 4 rays per SIMD instruction (the rays'
/// lanes, not the boxes', so one node fetch and one ordering serve the whole packet); a child is
/// visited with the rays whose box test passed, and leaves run the single-ray test for each of
/// them. Per ray the box test is the single-ray one, so every ray gets the answer closest_hit /
/// any_hit gives it (up to near-ties at sliver triangles, whose order-dependence tests/test_bvh.cpp
/// bounds).
template <int K>
struct PacketStack {
  static constexpr int kSize = kStackEntries;
  ChildRef ref[kSize];
  uint32_t mask[kSize];
  alignas(16) float tnear[kSize][4 * K];
};

/// A packet's rays in lanes: origins, reciprocal directions, [tmin, tmax]; which lanes hold a
/// valid ray, which a ray with a zero direction component (flat: its far planes need
/// BoxRay::org_far), and per axis which point its negative way (lanes past n repeat ray 0).
template <int K>
struct PacketLanes {
  static constexpr int N = 4 * K;
  alignas(16) float ox[N], oy[N], oz[N], ix[N], iy[N], iz[N], tmin[N], tmax[N];
  uint32_t alive = 0, flat = 0;
  uint32_t negative[3] = {0, 0, 0};
  /// Four rays at a time, their 8 floats (o, d, tmin, tmax) transposed into lanes: one reciprocal
  /// per axis and group (safe_inverse lane by lane, so the same bits as per ray).
  PT_FORCEINLINE void load(const Ray* rays, int n) {
    const uint32_t in_packet = n >= N ? (1u << N) - 1u : (1u << n) - 1u;  // lanes that hold one of the n rays
    for (int g = 0; g < K; ++g) {
      vfloat4 v[8];
      for (int k = 0; k < 4; ++k) {
        const int l = 4 * g + k;
        const float* f = &rays[l < n ? l : 0].o.x;
        v[k] = vfloat4::load_unaligned(f);          // o.x o.y o.z d.x
        v[4 + k] = vfloat4::load_unaligned(f + 4);  // d.y d.z tmin tmax
        alive |= uint32_t(ray_is_valid(v[k], v[4 + k])) << l;
      }
      transpose4(v[0], v[1], v[2], v[3]);  // ox, oy, oz, dx
      transpose4(v[4], v[5], v[6], v[7]);  // dy, dz, tmin, tmax
      const vfloat4 d[3] = {v[3], v[4], v[5]};
      float* inv_row[3] = {ix + 4 * g, iy + 4 * g, iz + 4 * g};
      for (int a = 0; a < 3; ++a) {
        vbool4 fl;
        const vfloat4 iv = BoxRay::safe_inverse(d[a], fl);
        iv.store_aligned(inv_row[a]);
        flat |= (lane_mask(fl) << (4 * g)) & in_packet;
        negative[a] |= lane_mask(iv < vfloat4(0.f)) << (4 * g);
      }
      v[0].store_aligned(ox + 4 * g);
      v[1].store_aligned(oy + 4 * g);
      v[2].store_aligned(oz + 4 * g);
      v[6].store_aligned(tmin + 4 * g);
      v[7].store_aligned(tmax + 4 * g);
    }
    alive &= in_packet;
  }
  /// The lanes of cur_mask whose rays enter child i of nd, their entry distances into tn.
  PT_FORCEINLINE uint32_t enter(const WideNode& nd, int i, const int near_idx[3], const int far_idx[3], uint32_t cur_mask,
                                float* tn_out) const {
    const vfloat4 nx(nd.bounds[near_idx[0]][i]), fx(nd.bounds[far_idx[0]][i]), ny(nd.bounds[near_idx[1]][i]), fy(nd.bounds[far_idx[1]][i]),
        nz(nd.bounds[near_idx[2]][i]), fz(nd.bounds[far_idx[2]][i]);
    uint32_t m = 0;
    for (int g = 0; g < K; ++g) {
      const uint32_t gmask = cur_mask >> (4 * g) & 0xfu;
      if (!gmask) continue;
      const vfloat4 gox = vfloat4::load_aligned(ox + 4 * g), goy = vfloat4::load_aligned(oy + 4 * g),
                    goz = vfloat4::load_aligned(oz + 4 * g);
      const vfloat4 gix = vfloat4::load_aligned(ix + 4 * g), giy = vfloat4::load_aligned(iy + 4 * g),
                    giz = vfloat4::load_aligned(iz + 4 * g);
      const vfloat4 tn =
          xsimd::max(xsimd::max((nx - gox) * gix, (ny - goy) * giy), xsimd::max((nz - goz) * giz, vfloat4::load_aligned(tmin + 4 * g)));
      const vfloat4 tf =
          xsimd::min(xsimd::min((fx - gox) * gix, (fy - goy) * giy), xsimd::min((fz - goz) * giz, vfloat4::load_aligned(tmax + 4 * g))) *
          vfloat4(kFarScale);
      m |= (lane_mask(tn <= tf) & gmask) << (4 * g);
      tn.store_aligned(tn_out + 4 * g);
    }
    return m;
  }
};

template <bool Tris, bool Spheres, bool Any, int K>
void trace_packet(const Bvh& bvh, const Scene& scene, const Ray* rays, int n, Hit* hits, uint8_t* occluded, TraceCounters& c) {
  constexpr int N = 4 * K;
  PacketLanes<K> lanes;
  lanes.load(rays, n);
  float* const tmax = lanes.tmax;
  uint32_t alive = lanes.alive;
  const uint32_t flat = lanes.flat;
  const uint32_t* negative = lanes.negative;
  WatertightRay wr[N];
  bool wr_ready = false;
  Hit best[N];
  // Packets share near/far planes: one octant for all their rays (coherent rays); a packet whose
  // rays point into different octants, or that holds a ray with a zero direction component (whose
  // far planes are measured from BoxRay::org_far), is traced ray by ray.
  auto ray_by_ray = [&] {
    for (int l = 0; l < n; ++l) {
      if constexpr (Any)
        occluded[l] = any_hit<Tris, Spheres, true>(bvh, scene, rays[l], c);
      else
        hits[l] = closest_hit<Tris, Spheres, true>(bvh, scene, rays[l], c);
    }
  };
  if (flat) {
    ray_by_ray();
    return;
  }
  int near_idx[3], far_idx[3];
  if (alive) {
    for (int a = 0; a < 3; ++a) {
      const uint32_t neg = negative[a] & alive;
      if (neg != 0 && neg != alive) {
        ray_by_ray();
        return;
      }
      near_idx[a] = 2 * a + (neg != 0);
      far_idx[a] = 2 * a + 1 - (neg != 0);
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
      if (!ref::is_leaf(cur)) {
        const WideNode& nd = bvh.node(cur);
        nodes += uint64_t(__builtin_popcount(cur_mask));
        ChildRef cref[kNodeWidth];
        uint32_t cmask[kNodeWidth];
        float cdist[kNodeWidth];
        alignas(16) float ctn[kNodeWidth][N];
        int k = 0;
        for (int i = 0; i < kNodeWidth; ++i) {
          if (nd.child[i] == kEmptyChild) continue;
          const uint32_t m = lanes.enter(nd, i, near_idx, far_idx, cur_mask, ctn[k]);
          if (!m) continue;
          // Order by the entry distance of the first ray that hits the child.
          cref[k] = nd.child[i];
          cmask[k] = m;
          cdist[k] = ctn[k][__builtin_ctz(m)];
          ++k;
        }
        if (k) {
          // Children nearest first: push the far ones, the farthest first.
          int order[kNodeWidth];
          for (int a = 0; a < k; ++a) order[a] = a;
          for (int a = 1; a < k; ++a)
            for (int b = a; b > 0 && cdist[order[b - 1]] > cdist[order[b]]; --b) std::swap(order[b - 1], order[b]);
          for (int a = k - 1; a >= 1; --a) {
            const int ci = order[a];
            PT_DEBUG_ASSERT(sp < kStackEntries);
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
        // The triangle tests' set-up at the packet's first leaf: packets that reach none (camera
        // rays past the scene's edge) skip it.
        if (!wr_ready) {
          for (int l = 0; l < N; ++l) wr[l] = WatertightRay(rays[l < n ? l : 0].d);
          wr_ready = true;
        }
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
            const vbool4 in_front =
                vfloat4::load_aligned(st.tnear[sp] + 4 * g) <= vfloat4::load_aligned(tmax + 4 * g) * vfloat4(kCullScale);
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
    if constexpr (Any)
      occluded[l] = ((alive >> l & 1u) == 0) && ray_is_valid(rays[l]);
    else
      hits[l] = best[l];
  }
}

}  // namespace pt

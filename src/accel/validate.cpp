#include "accel/validate.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

namespace pt {

namespace {
/// f(id) for each triangle a leaf reference holds: its lanes of its packs, padding left out.
template <class F>
void each_leaf_triangle(const Bvh& bvh, ChildRef leaf, F&& f) {
  const LeafRecord L = bvh.leaf(leaf);
  for (uint32_t k = 0; k < L.tri_count; ++k) {
    const Tri4& p = bvh.pack(L.first_pack + k * kPackUnits);
    for (uint32_t m = bvh.leaf_lanes(leaf); m; m &= m - 1)
      if (p.prim[__builtin_ctz(m)] != kNoHit) f(p.prim[__builtin_ctz(m)]);
  }
}
}  // namespace

void measure_tree(Bvh& bvh) {
  BuildStats& st = bvh.stats;
  st.nodes = bvh.nodes().size();
  st.leaves = 0;
  st.leaf_records = bvh.leaves.size();
  st.tri_packs = bvh.tri_packs().size();
  st.depth = 0;
  st.sah_cost = 0;
  st.max_leaf_prims = 0;
  if (ref::is_empty(bvh.root)) return;
  const double root_area = std::max(1e-300, half_area(bvh.bounds));
  size_t leaf_prims = 0;
  // Recursion depth is the tree's, at most kMaxDepth (the build guarantees it).
  std::function<void(ChildRef, const Bounds3&, int)> walk = [&](ChildRef c, const Bounds3& b, int d) {
    st.depth = std::max(st.depth, d);
    const double rel = half_area(b) / root_area;
    if (ref::is_leaf(c)) {
      ++st.leaves;
      const LeafRecord L = bvh.leaf(c);
      st.sah_cost += rel * (L.tri_count + L.sph_count);
      int n = int(L.sph_count);
      each_leaf_triangle(bvh, c, [&](uint32_t) { ++n; });
      leaf_prims += size_t(n);
      st.max_leaf_prims = std::max(st.max_leaf_prims, n);
      return;
    }
    st.sah_cost += rel;
    const WideNode& n = bvh.node(c);
    for (int i = 0; i < kNodeWidth; ++i)
      if (n.child[i] != kEmptyChild) walk(n.child[i], child_box(n, i), d + 1);
  };
  walk(bvh.root, bvh.bounds, 1);
  st.avg_leaf_prims = st.leaves ? double(leaf_prims) / double(st.leaves) : 0.0;
}

std::vector<uint32_t> leaf_triangles(const Bvh& bvh, ChildRef leaf) {
  std::vector<uint32_t> ids;
  each_leaf_triangle(bvh, leaf, [&](uint32_t id) { ids.push_back(id); });
  return ids;
}

std::vector<std::vector<uint32_t>> leaf_triangles(const Bvh& bvh) {
  std::vector<std::vector<uint32_t>> out;
  if (ref::is_empty(bvh.root)) return out;
  std::vector<ChildRef> stack{bvh.root};  // at most kStackEntries entries, as in the walk
  while (!stack.empty()) {
    const ChildRef c = stack.back();
    stack.pop_back();
    if (ref::is_leaf(c)) {
      out.push_back(leaf_triangles(bvh, c));
      continue;
    }
    const WideNode& n = bvh.node(c);
    for (int i = kNodeWidth - 1; i >= 0; --i)  // child 0 on top: depth first, in child order
      if (n.child[i] != kEmptyChild) stack.push_back(n.child[i]);
  }
  return out;
}

std::string validate_bvh(const Bvh& bvh, const Scene& scene, const std::vector<uint8_t>* tri_mask) {
  const size_t nt = scene.tris.size(), ns = bvh.has_spheres ? scene.spheres.size() : 0;
  std::vector<int> seen_t(nt, 0), seen_s(ns, 0);
  // Spatial splits: a triangle may sit in several leaves, each box holding a part of it; every
  // vertex must then lie in the box of a leaf that holds the triangle.
  const bool split = bvh.stats.split_refs > 0;
  std::vector<uint8_t> covered(split ? nt : 0, 0);
  std::string err;
  auto inside = [](const Bounds3& outer, const Vec3& lo, const Vec3& hi) {
    return outer.lo.x <= lo.x && outer.lo.y <= lo.y && outer.lo.z <= lo.z && outer.hi.x >= hi.x && outer.hi.y >= hi.y && outer.hi.z >= hi.z;
  };
  std::function<void(ChildRef, const Bounds3&, int)> walk = [&](ChildRef c, const Bounds3& b, int d) {
    if (!err.empty()) return;
    if (d > kMaxDepth) {
      err = "depth above kMaxDepth (" + std::to_string(kMaxDepth) + ")";
      return;
    }
    if (!bvh.valid_ref(c)) {
      err = ref::is_leaf(c) ? "leaf reference out of range" : "node reference out of range";
      return;
    }
    if (ref::is_leaf(c)) {
      const LeafRecord L = bvh.leaf(c);
      for (uint32_t k = 0; k < L.tri_count; ++k) {
        const uint32_t pr = L.first_pack + k * kPackUnits;
        if (!bvh.valid_pack(pr)) {
          err = "pack reference out of range";
          return;
        }
        const Tri4& p = bvh.pack(pr);
        for (uint32_t m = bvh.leaf_lanes(c); m; m &= m - 1) {
          uint32_t t = p.prim[__builtin_ctz(m)];
          if (t == kNoHit) continue;
          if (t >= nt) {
            err = "triangle id out of range";
            return;
          }
          ++seen_t[t];
          Vec3 v0, v1, v2;
          scene.tris.corners(t, v0, v1, v2);
          Vec3 lo = glm::min(v0, glm::min(v1, v2)), hi = glm::max(v0, glm::max(v1, v2));
          if (split) {
            const bool overlaps = b.lo.x <= hi.x && b.lo.y <= hi.y && b.lo.z <= hi.z && b.hi.x >= lo.x && b.hi.y >= lo.y && b.hi.z >= lo.z;
            if (!overlaps) {
              err = "a box holds triangle " + std::to_string(t) + " but misses it";
              return;
            }
            const Vec3 v[3] = {v0, v1, v2};
            for (int k = 0; k < 3; ++k)
              if (inside(b, v[k], v[k])) covered[t] |= uint8_t(1u << k);
          } else if (!inside(b, lo, hi)) {
            err = "a box does not enclose triangle " + std::to_string(t);
            return;
          }
        }
      }
      for (uint32_t k = 0; k < L.sph_count; ++k) {
        uint32_t s = bvh.sphere_order[L.sph_first + k];
        if (s >= ns) {
          err = "sphere id out of range";
          return;
        }
        ++seen_s[s];
        Vec3 c0 = scene.spheres.center(s);
        float r = scene.spheres.r[s];
        if (!inside(b, c0 - Vec3(r), c0 + Vec3(r))) {
          err = "a box does not enclose sphere " + std::to_string(s);
          return;
        }
      }
      return;
    }
    const WideNode& n = bvh.node(c);
    for (int i = 0; i < kNodeWidth; ++i) {
      for (int k = 0; k < 6; ++k)
        if (std::isnan(n.bounds[k][i])) {
          err = "NaN in a node box";
          return;
        }
      if (n.child[i] == kEmptyChild) continue;
      const Bounds3 cb = child_box(n, i);
      if (!inside(b, cb.lo, cb.hi)) {
        err = "a child box pokes out of its parent";
        return;
      }
      walk(n.child[i], cb, d + 1);
    }
  };
  if (bvh.stats.primitives == 0) return bvh.root == kEmptyChild ? "" : "root of an empty tree";
  walk(bvh.root, bvh.bounds, 1);
  if (!err.empty()) return err;
  for (size_t t = 0; t < nt; ++t) {
    const bool want = !tri_mask || (*tri_mask)[t];
    if (split ? ((seen_t[t] > 0) != want || (want && covered[t] != 7)) : seen_t[t] != (want ? 1 : 0))
      return "triangle " + std::to_string(t) + " appears " + std::to_string(seen_t[t]) + " times" +
             (split && want && covered[t] != 7 ? " and a vertex lies in none of its leaves" : "");
  }
  for (size_t s = 0; s < ns; ++s)
    if (seen_s[s] != 1) return "sphere " + std::to_string(s) + " appears " + std::to_string(seen_s[s]) + " times";
  return "";
}

}  // namespace pt

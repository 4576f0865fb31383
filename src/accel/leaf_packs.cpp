// Leaf packs of a triangle-only tree: each leaf's 1 to 4 triangles share a Tri4 pack with its
// siblings' (accel/build.cpp calls share_packs after the tree is built).
#include "accel/build_parts.hpp"

#include <stdexcept>
#include <string>

namespace pt::bvh_build {

/// How far back a leaf looks for a pack with room (perf/README.md: the bytes per triangle of
/// windows of 4, 16 and 64 packs).
constexpr size_t kPackWindow = 64;

/// Packs for a triangle-only tree's leaves (each 1 to 4 triangles): node by node in depth-first
/// order, a node's leaf children largest first, each into the first pack with room among the last
/// kPackWindow (first-fit decreasing), so siblings and near cousins, tested after one another, are
/// in the same cache lines. Sets each leaf's pack index (leaf_pack[l]) and first lane, and each
/// pack's used lanes; returns the pack count.
size_t share_packs(const Subtree& tree, std::vector<uint32_t>& leaf_pack, std::vector<uint8_t>& leaf_lane,
                   std::vector<uint8_t>& pack_fill) {
  pack_fill.clear();
  auto place = [&](const ChildRef* child, int n) {
    uint32_t kid[kNodeWidth], size[kNodeWidth];
    int nk = 0;
    for (int i = 0; i < n; ++i) {
      if (ref::is_empty(child[i]) || !ref::is_leaf(child[i])) continue;
      const uint32_t l = ref::record(child[i]);
      const uint32_t s = tree.leaf_spans[l].second - tree.leaf_spans[l].first;
      if (s < 1 || s > 4) throw std::logic_error("BVH build: a triangle-only leaf of " + std::to_string(s) + " triangles");
      int k = nk++;
      for (; k > 0 && size[k - 1] < s; --k) kid[k] = kid[k - 1], size[k] = size[k - 1];  // stable, largest first
      kid[k] = l;
      size[k] = s;
    }
    const size_t first = pack_fill.size() > kPackWindow ? pack_fill.size() - kPackWindow : 0;
    for (int i = 0; i < nk; ++i) {
      size_t j = first;
      while (j < pack_fill.size() && pack_fill[j] + size[i] > 4) ++j;
      if (j == pack_fill.size()) pack_fill.push_back(0);
      leaf_pack[kid[i]] = uint32_t(j);
      leaf_lane[kid[i]] = pack_fill[j];
      pack_fill[j] = uint8_t(pack_fill[j] + size[i]);
    }
  };
  for (const WideNode& n : tree.nodes) place(n.child, kNodeWidth);
  if (tree.nodes.empty() && !tree.leaf_spans.empty()) {
    const ChildRef root = ref::make_leaf(0);
    place(&root, 1);
  }
  return pack_fill.size();
}

}  // namespace pt::bvh_build

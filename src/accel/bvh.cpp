// The built tree's own members: reference checks, storage and the node layout's final pass.
#include "accel/bvh.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace pt {

bool Bvh::valid_ref(ChildRef c) const {
  if (ref::is_empty(c)) return false;
  if (!ref::is_leaf(c)) return ref::node(c) % kNodeUnits == 0 && ref::node(c) / kNodeUnits < node_count_;
  if (!leaves_are_packs()) return ref::record(c) < leaves.size();
  if (ref::lane(c) + ref::prims(c) > 4 || !valid_pack(ref::pack(c))) return false;
  const Tri4& p = pack(ref::pack(c));
  for (uint32_t m = ref::lanes(c); m; m &= m - 1)
    if (p.prim[__builtin_ctz(m)] == kNoHit) return false;  // every lane it claims holds a triangle
  return true;
}

bool Bvh::valid_pack(uint32_t ref) const {
  const size_t off = size_t(ref) * kRefUnit;
  return off >= pack_offset() && (off - pack_offset()) % sizeof(Tri4) == 0 && (off - pack_offset()) / sizeof(Tri4) < pack_count_;
}

Span<Tri4> Bvh::allocate(size_t nodes, size_t packs) {
  const size_t bytes = nodes * sizeof(WideNode) + packs * sizeof(Tri4);
  // References hold 31-bit offsets in kRefUnit-byte units and 31-bit leaf indices; pack leaves
  // 29-bit offsets.
  if (leaves_are_packs() ? bytes / kRefUnit > ref::kMaxPackOffset : bytes / kRefUnit > ref::kMaxIndex || leaves.size() > ref::kMaxIndex)
    throw std::length_error("BVH of " + std::to_string(bytes >> 20) + " MiB: references address at most " +
                            (leaves_are_packs() ? "4" : "16") + " GiB");
  node_count_ = nodes;
  pack_count_ = packs;
  storage_.clear();
  storage_.resize((bytes + sizeof(Line) - 1) / sizeof(Line));  // not zeroed (PageAllocator)
  return tri_packs();
}

void Bvh::set_nodes(Span<const WideNode> nodes, const std::vector<uint32_t>& leaf_packs, const std::vector<ChildRef>& pack_leaves) {
  if (nodes.size() != node_count_) throw std::logic_error("Bvh::set_nodes: node count differs from allocate()");
  static_assert(sizeof(WideNode) % 32 == 0 && sizeof(Tri4) % 32 == 0 && 32 / kRefUnit == 4,
                "pack offsets are multiples of 4 units: the low 2 bits hold the count");
  auto rewrite = [&](ChildRef c) {
    if (ref::is_empty(c)) return c;
    if (!ref::is_leaf(c)) return node_ref(ref::node(c));
    if (!leaves_are_packs()) return c;
    if (ref::record(c) >= pack_leaves.size()) throw std::logic_error("Bvh::set_nodes: a leaf without its pack reference");
    return pack_leaves[ref::record(c)];
  };
  WideNode* out = reinterpret_cast<WideNode*>(const_cast<unsigned char*>(base()));
  for (size_t i = 0; i < nodes.size(); ++i) {
    out[i] = nodes[i];
    for (ChildRef& c : out[i].child) c = rewrite(c);
  }
  root = rewrite(root);
  if (leaves_are_packs()) {
    leaves.clear();  // the references now address the packs
    leaves.shrink_to_fit();
  }
  for (size_t r = 0; r < leaves.size(); ++r) leaves[r].first_pack = pack_ref(leaf_packs[r]);
}

size_t BuildStats::bytes() const { return nodes * sizeof(WideNode) + leaf_records * sizeof(LeafRecord) + tri_packs * sizeof(Tri4); }

}  // namespace pt

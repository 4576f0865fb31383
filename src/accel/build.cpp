// Binned SAH build (Wald 2007, "On fast Construction of SAH-based Bounding Volume Hierarchies"),
// splitting each BVH4 node's range twice or three times, largest child first, so the 4-wide tree
// comes out directly without a binary intermediate. Subtrees above a size threshold are TBB tasks;
// their output is appended in a fixed order, so the tree does not depend on the thread count.
#include "accel/bvh4.hpp"
#include "accel/intersect.hpp"

#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <functional>

namespace pt {

namespace {

struct PrimRef {
  Vec3 lo, hi;
  Vec3 c;
  uint32_t id;
};

struct Range {
  uint32_t begin = 0, end = 0;
  Bounds3 box, cbox;
  uint32_t size() const { return end - begin; }
};

struct Subtree {
  std::vector<Node4> nodes;
  std::vector<Range> leaves;
};

double half_area_d(const Bounds3& b) {
  if (!b.valid()) return 0.0;
  double x = double(b.hi.x) - b.lo.x, y = double(b.hi.y) - b.lo.y, z = double(b.hi.z) - b.lo.z;
  return x * y + y * z + z * x;
}

class Builder {
 public:
  Builder(std::vector<PrimRef>& refs, const BuildOptions& opt) : refs_(refs), opt_(opt) {}

  Range make_range(uint32_t b, uint32_t e) const {
    Range r{b, e, {}, {}};
    for (uint32_t i = b; i < e; ++i) {
      r.box.grow(refs_[i].lo);
      r.box.grow(refs_[i].hi);
      r.cbox.grow(refs_[i].c);
    }
    return r;
  }

  /// Split r in two; always succeeds for r.size() >= 2 (falls back to the object median).
  void split(const Range& r, int depth, Range& left, Range& right) {
    const int nb = opt_.bins;
    int best_axis = -1, best_bin = -1;
    double best_cost = std::numeric_limits<double>::infinity();
    uint32_t best_imbalance = 0xffffffffu;
    const bool sah = depth < 48;  // beyond that, medians keep the depth logarithmic
    if (sah) {
      for (int axis = 0; axis < 3; ++axis) {
        double lo = r.cbox.lo[axis], ext = double(r.cbox.hi[axis]) - lo;
        if (!(ext > 0)) continue;
        double scale = nb / ext;
        Bounds3 bb[64];
        uint32_t cnt[64] = {};
        for (uint32_t i = r.begin; i < r.end; ++i) {
          int b = std::min(nb - 1, int((refs_[i].c[axis] - lo) * scale));
          bb[b].grow(refs_[i].lo);
          bb[b].grow(refs_[i].hi);
          ++cnt[b];
        }
        double right_area[64];
        uint32_t right_cnt[64];
        Bounds3 acc;
        uint32_t n = 0;
        for (int b = nb - 1; b > 0; --b) {
          acc.grow(bb[b]);
          n += cnt[b];
          right_area[b] = half_area_d(acc);
          right_cnt[b] = n;
        }
        acc = Bounds3();
        n = 0;
        for (int b = 0; b < nb - 1; ++b) {
          acc.grow(bb[b]);
          n += cnt[b];
          if (n == 0 || right_cnt[b + 1] == 0) continue;
          // Leaves are tested 4 primitives at a time: count in packs.
          double cost = half_area_d(acc) * ((n + 3) / 4) + right_area[b + 1] * ((right_cnt[b + 1] + 3) / 4);
          // Equal costs (zero-area boxes make every split cost 0): take the most balanced one, so
          // degenerate input still gets a shallow tree.
          const uint32_t imbalance = n > right_cnt[b + 1] ? n - right_cnt[b + 1] : right_cnt[b + 1] - n;
          if (cost < best_cost || (cost == best_cost && imbalance < best_imbalance)) {
            best_imbalance = imbalance;
            best_cost = cost;
            best_axis = axis;
            best_bin = b;
          }
        }
      }
    }
    uint32_t mid;
    if (best_axis >= 0) {
      double lo = r.cbox.lo[best_axis], ext = double(r.cbox.hi[best_axis]) - lo;
      double scale = nb / ext;
      int axis = best_axis, bin = best_bin;
      auto it = std::partition(refs_.begin() + r.begin, refs_.begin() + r.end, [&](const PrimRef& p) {
        return std::min(nb - 1, int((p.c[axis] - lo) * scale)) <= bin;
      });
      mid = uint32_t(it - refs_.begin());
    } else {
      mid = r.begin + r.size() / 2;
    }
    if (mid == r.begin || mid == r.end) {
      // Identical centroids (or a failed partition): object median along the widest axis.
      Vec3 e = r.cbox.extent();
      int axis = (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
      mid = r.begin + r.size() / 2;
      std::nth_element(refs_.begin() + r.begin, refs_.begin() + mid, refs_.begin() + r.end,
                       [axis](const PrimRef& a, const PrimRef& b) {
                         return a.c[axis] < b.c[axis] || (a.c[axis] == b.c[axis] && a.id < b.id);
                       });
    }
    left = make_range(r.begin, mid);
    right = make_range(mid, r.end);
  }

  ChildRef build(const Range& r, int depth, Subtree& out) {
    if (r.size() <= uint32_t(opt_.max_leaf)) {
      out.leaves.push_back(r);
      return kLeafBit | uint32_t(out.leaves.size() - 1);
    }
    Range kids[4];
    int nk = 1;
    kids[0] = r;
    while (nk < 4) {
      int pick = -1;
      double best = -1;
      for (int i = 0; i < nk; ++i) {
        if (kids[i].size() <= uint32_t(opt_.max_leaf)) continue;
        const double a = half_area_d(kids[i].box);
        // Largest box first; equal boxes (identical or zero-area input): the largest range.
        if (a > best || (a == best && pick >= 0 && kids[i].size() > kids[pick].size())) {
          best = a;
          pick = i;
        }
      }
      if (pick < 0) break;
      Range a, b;
      split(kids[pick], depth, a, b);
      kids[pick] = a;
      kids[nk++] = b;
    }
    const uint32_t node_index = uint32_t(out.nodes.size());
    out.nodes.emplace_back();
    ChildRef refs[4] = {kEmptyChild, kEmptyChild, kEmptyChild, kEmptyChild};
    Subtree subs[4];
    bool parallel[4] = {};
    tbb::task_group tg;
    for (int i = 0; i < nk; ++i) {
      if (kids[i].size() > opt_.parallel_threshold) {
        parallel[i] = true;
        tg.run([this, &kids, &subs, &refs, i, depth] { refs[i] = build(kids[i], depth + 1, subs[i]); });
      }
    }
    for (int i = 0; i < nk; ++i)
      if (!parallel[i]) refs[i] = build(kids[i], depth + 1, out);
    tg.wait();
    for (int i = 0; i < nk; ++i)
      if (parallel[i]) refs[i] = append(out, std::move(subs[i]), refs[i]);
    Node4& node = out.nodes[node_index];
    for (int i = 0; i < 4; ++i) {
      const bool used = i < nk;
      const Bounds3& b = kids[i < nk ? i : 0].box;
      node.bounds[0][i] = used ? b.lo.x : kInf;
      node.bounds[1][i] = used ? b.hi.x : -kInf;
      node.bounds[2][i] = used ? b.lo.y : kInf;
      node.bounds[3][i] = used ? b.hi.y : -kInf;
      node.bounds[4][i] = used ? b.lo.z : kInf;
      node.bounds[5][i] = used ? b.hi.z : -kInf;
      node.child[i] = used ? refs[i] : kEmptyChild;
      node.pad[i] = 0;
    }
    return node_index;
  }

  /// Append a subtree built on its own, shifting its local references.
  static ChildRef append(Subtree& out, Subtree&& sub, ChildRef root) {
    const uint32_t noff = uint32_t(out.nodes.size()), loff = uint32_t(out.leaves.size());
    auto shift = [&](ChildRef c) {
      if (c == kEmptyChild) return c;
      return (c & kLeafBit) ? (kLeafBit | ((c & ~kLeafBit) + loff)) : c + noff;
    };
    for (Node4& n : sub.nodes) {
      for (auto& c : n.child) c = shift(c);
      out.nodes.push_back(n);
    }
    out.leaves.insert(out.leaves.end(), sub.leaves.begin(), sub.leaves.end());
    return shift(root);
  }

 private:
  std::vector<PrimRef>& refs_;
  BuildOptions opt_;
};

}  // namespace

size_t BuildStats::bytes() const {
  return nodes * sizeof(Node4) + leaves * sizeof(LeafRecord) + tri_packs * sizeof(Tri4);
}

Bvh4 build_bvh4(const Scene& scene, const BuildOptions& opt_in, const std::vector<uint8_t>* tri_mask,
                bool include_spheres) {
  auto t0 = std::chrono::steady_clock::now();
  BuildOptions opt = opt_in;
  opt.bins = std::max(2, std::min(64, opt.bins));
  opt.max_leaf = std::max(1, std::min(4, opt.max_leaf));
  Bvh4 bvh;
  const size_t ns = include_spheres ? scene.spheres.size() : 0;
  std::vector<uint32_t> tri_ids;
  tri_ids.reserve(scene.tris.size());
  for (size_t i = 0; i < scene.tris.size(); ++i)
    if (!tri_mask || (*tri_mask)[i]) tri_ids.push_back(uint32_t(i));
  const size_t nt = tri_ids.size();
  bvh.has_tris = nt > 0;
  bvh.has_spheres = ns > 0;
  std::vector<PrimRef> refs(nt + ns);
  for (size_t k = 0; k < nt; ++k) {
    const uint32_t i = tri_ids[k];
    Vec3 a, b, c;
    scene.tris.corners(i, a, b, c);
    PrimRef& r = refs[k];
    r.lo = glm::min(a, glm::min(b, c));
    r.hi = glm::max(a, glm::max(b, c));
    r.c = 0.5f * r.lo + 0.5f * r.hi;
    r.id = uint32_t(i);
  }
  for (size_t i = 0; i < ns; ++i) {
    PrimRef& r = refs[nt + i];
    Vec3 c = scene.spheres.center(i);
    float rad = scene.spheres.r[i];
    // Conservative: the float sums may round inward.
    r.lo = Vec3(next_float_down(c.x - rad), next_float_down(c.y - rad), next_float_down(c.z - rad));
    r.hi = Vec3(next_float_up(c.x + rad), next_float_up(c.y + rad), next_float_up(c.z + rad));
    r.c = c;
    r.id = uint32_t(i) | kSphereBit;
  }
  bvh.stats.primitives = refs.size();
  if (refs.empty()) return bvh;

  Builder builder(refs, opt);
  Subtree tree;
  Range all = builder.make_range(0, uint32_t(refs.size()));
  bvh.bounds = all.box;
  bvh.root = builder.build(all, 0, tree);
  bvh.nodes = std::move(tree.nodes);

  // Leaf packs: triangles in Tri4 packs, spheres listed after them.
  bvh.leaves.reserve(tree.leaves.size());
  for (const Range& lr : tree.leaves) {
    LeafRecord rec;
    rec.tri_first = uint32_t(bvh.tri_packs.size());
    rec.sph_first = uint32_t(bvh.sphere_order.size());
    std::vector<uint32_t> tris;
    for (uint32_t i = lr.begin; i < lr.end; ++i) {
      if (refs[i].id & kSphereBit) bvh.sphere_order.push_back(refs[i].id & ~kSphereBit);
      else tris.push_back(refs[i].id);
    }
    std::sort(tris.begin(), tris.end());
    for (size_t k = 0; k < tris.size(); k += 4) {
      Tri4 p;
      for (int lane = 0; lane < 4; ++lane) {
        bool used = k + lane < tris.size();
        uint32_t t = tris[used ? k + lane : k];
        Vec3 v[3];
        scene.tris.corners(t, v[0], v[1], v[2]);
        for (int vi = 0; vi < 3; ++vi)
          for (int ax = 0; ax < 3; ++ax) p.v[vi][ax][lane] = v[vi][ax];
        p.prim[lane] = used ? t : kNoHit;
      }
      bvh.tri_packs.push_back(p);
      ++rec.tri_count;
    }
    rec.sph_count = uint16_t(bvh.sphere_order.size() - rec.sph_first);
    bvh.leaves.push_back(rec);
  }

  // Statistics: depth, SAH cost (traversal 1 per node, 1 per leaf pack), leaf sizes.
  BuildStats& st = bvh.stats;
  st.nodes = bvh.nodes.size();
  st.leaves = bvh.leaves.size();
  st.tri_packs = bvh.tri_packs.size();
  const double root_area = std::max(1e-300, half_area_d(bvh.bounds));
  size_t leaf_prims = 0;
  std::function<void(ChildRef, const Bounds3&, int)> walk = [&](ChildRef c, const Bounds3& b, int d) {
    st.depth = std::max(st.depth, d);
    double rel = half_area_d(b) / root_area;
    if (c & kLeafBit) {
      const LeafRecord& L = bvh.leaves[c & ~kLeafBit];
      st.sah_cost += rel * (L.tri_count + L.sph_count);
      int n = 0;
      for (uint32_t k = 0; k < L.tri_count; ++k)
        for (int lane = 0; lane < 4; ++lane) n += bvh.tri_packs[L.tri_first + k].prim[lane] != kNoHit;
      n += L.sph_count;
      leaf_prims += size_t(n);
      st.max_leaf_prims = std::max(st.max_leaf_prims, n);
      return;
    }
    st.sah_cost += rel;
    const Node4& n = bvh.nodes[c];
    for (int i = 0; i < 4; ++i) {
      if (n.child[i] == kEmptyChild) continue;
      Bounds3 cb;
      cb.lo = Vec3(n.bounds[0][i], n.bounds[2][i], n.bounds[4][i]);
      cb.hi = Vec3(n.bounds[1][i], n.bounds[3][i], n.bounds[5][i]);
      walk(n.child[i], cb, d + 1);
    }
  };
  walk(bvh.root, bvh.bounds, 1);
  st.avg_leaf_prims = st.leaves ? double(leaf_prims) / double(st.leaves) : 0.0;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return bvh;
}

std::string validate_bvh4(const Bvh4& bvh, const Scene& scene, const std::vector<uint8_t>* tri_mask) {
  const size_t nt = scene.tris.size(), ns = bvh.has_spheres ? scene.spheres.size() : 0;
  std::vector<int> seen_t(nt, 0), seen_s(ns, 0);
  std::string err;
  auto inside = [](const Bounds3& outer, const Vec3& lo, const Vec3& hi) {
    return outer.lo.x <= lo.x && outer.lo.y <= lo.y && outer.lo.z <= lo.z && outer.hi.x >= hi.x &&
           outer.hi.y >= hi.y && outer.hi.z >= hi.z;
  };
  std::function<void(ChildRef, const Bounds3&, int)> walk = [&](ChildRef c, const Bounds3& b, int d) {
    if (!err.empty()) return;
    if (d > 200) { err = "depth above 200"; return; }
    if (c & kLeafBit) {
      uint32_t li = c & ~kLeafBit;
      if (li >= bvh.leaves.size()) { err = "leaf index out of range"; return; }
      const LeafRecord& L = bvh.leaves[li];
      for (uint32_t k = 0; k < L.tri_count; ++k) {
        const Tri4& p = bvh.tri_packs[L.tri_first + k];
        for (int lane = 0; lane < 4; ++lane) {
          uint32_t t = p.prim[lane];
          if (t == kNoHit) continue;
          if (t >= nt) { err = "triangle id out of range"; return; }
          ++seen_t[t];
          Vec3 v0, v1, v2;
          scene.tris.corners(t, v0, v1, v2);
          Vec3 lo = glm::min(v0, glm::min(v1, v2)), hi = glm::max(v0, glm::max(v1, v2));
          if (!inside(b, lo, hi)) { err = "a box does not enclose triangle " + std::to_string(t); return; }
        }
      }
      for (uint32_t k = 0; k < L.sph_count; ++k) {
        uint32_t s = bvh.sphere_order[L.sph_first + k];
        if (s >= ns) { err = "sphere id out of range"; return; }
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
    if (c >= bvh.nodes.size()) { err = "node index out of range"; return; }
    const Node4& n = bvh.nodes[c];
    for (int i = 0; i < 4; ++i) {
      for (int k = 0; k < 6; ++k)
        if (std::isnan(n.bounds[k][i])) { err = "NaN in a node box"; return; }
      if (n.child[i] == kEmptyChild) continue;
      Bounds3 cb;
      cb.lo = Vec3(n.bounds[0][i], n.bounds[2][i], n.bounds[4][i]);
      cb.hi = Vec3(n.bounds[1][i], n.bounds[3][i], n.bounds[5][i]);
      if (!inside(b, cb.lo, cb.hi)) { err = "a child box pokes out of its parent"; return; }
      walk(n.child[i], cb, d + 1);
    }
  };
  if (bvh.stats.primitives == 0) return bvh.root == kEmptyChild ? "" : "root of an empty tree";
  walk(bvh.root, bvh.bounds, 1);
  if (!err.empty()) return err;
  for (size_t t = 0; t < nt; ++t)
    if (seen_t[t] != ((!tri_mask || (*tri_mask)[t]) ? 1 : 0)) return "triangle " + std::to_string(t) + " appears " + std::to_string(seen_t[t]) + " times";
  for (size_t s = 0; s < ns; ++s)
    if (seen_s[s] != 1) return "sphere " + std::to_string(s) + " appears " + std::to_string(seen_s[s]) + " times";
  return "";
}

}  // namespace pt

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

// Triangle pre-splitting (Karras & Aila 2013, "Fast Parallel Construction of High-Quality Bounding
// Volume Hierarchies", sec. 4): long diagonal triangles get loose boxes that overlap everything;
// splitting their references at planes of a global dyadic grid before the SAH build gives tighter
// boxes where such triangles dominate (architecture). A triangle may then sit in several leaves.

/// Bounds of the part of triangle v inside box (Sutherland-Hodgman in double, rounded outward,
/// then clamped to the box's exact planes). Empty when the part is empty.
Bounds3 clipped_triangle_bounds(const Vec3 v[3], const Bounds3& box) {
  struct P { double x[3]; };
  P poly[16], next[16];
  int n = 3;
  for (int i = 0; i < 3; ++i)
    for (int a = 0; a < 3; ++a) poly[i].x[a] = v[i][a];
  for (int a = 0; a < 3 && n > 0; ++a)
    for (int side = 0; side < 2 && n > 0; ++side) {
      const double plane = side ? double(box.hi[a]) : double(box.lo[a]);
      auto inside = [&](const P& q) { return side ? q.x[a] <= plane : q.x[a] >= plane; };
      int m = 0;
      for (int i = 0; i < n; ++i) {
        const P& cur = poly[i];
        const P& nxt = poly[(i + 1) % n];
        const bool ci = inside(cur), ni = inside(nxt);
        if (ci) next[m++] = cur;
        if (ci != ni) {
          const double t = (plane - cur.x[a]) / (nxt.x[a] - cur.x[a]);
          P q;
          for (int k = 0; k < 3; ++k) q.x[k] = cur.x[k] + t * (nxt.x[k] - cur.x[k]);
          q.x[a] = plane;
          next[m++] = q;
        }
      }
      n = m;
      std::copy(next, next + n, poly);
    }
  Bounds3 out;
  if (n == 0) return out;
  double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], poly[i].x[a]);
      hi[a] = std::max(hi[a], poly[i].x[a]);
    }
  for (int a = 0; a < 3; ++a) {
    // Outward by one float ulp beyond the double value's rounding, then inside the box.
    out.lo[a] = std::max(box.lo[a], next_float_down(float(lo[a])));
    out.hi[a] = std::min(box.hi[a], next_float_up(float(hi[a])));
  }
  return out;
}

/// The splitting plane for a fragment box: the coarsest plane of the scene's dyadic grid strictly
/// inside the box along its longest axis (Karras & Aila), else its midpoint.
bool split_plane(const Bounds3& box, const Bounds3& scene_box, int& axis, float& pos) {
  const Vec3 e = box.extent();
  axis = (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
  const double slo = scene_box.lo[axis], sext = double(scene_box.hi[axis]) - slo;
  if (!(e[axis] > 0.f) || !(sext > 0)) return false;
  const double ulo = (double(box.lo[axis]) - slo) / sext, uhi = (double(box.hi[axis]) - slo) / sext;
  for (int level = 1; level <= 24; ++level) {
    const double cells = std::ldexp(1.0, level);
    const double k = std::floor(uhi * cells);
    if (k / cells > ulo) {
      pos = float(slo + sext * (k / cells));
      if (pos > box.lo[axis] && pos < box.hi[axis]) return true;
      break;
    }
  }
  pos = 0.5f * box.lo[axis] + 0.5f * box.hi[axis];
  return pos > box.lo[axis] && pos < box.hi[axis];
}

void split_reference(const Vec3 v[3], uint32_t id, const Bounds3& box, int count, const Bounds3& scene_box, std::vector<PrimRef>& out) {
  int axis;
  float pos;
  if (count > 0 && split_plane(box, scene_box, axis, pos)) {
    Bounds3 lb = box, rb = box;
    lb.hi[axis] = pos;
    rb.lo[axis] = pos;
    lb = clipped_triangle_bounds(v, lb);
    rb = clipped_triangle_bounds(v, rb);
    if (lb.valid() && rb.valid()) {
      const double el = lb.extent()[axis], er = rb.extent()[axis];
      const int rest = count - 1;
      const int nl = el + er > 0 ? int(std::lround(rest * el / (el + er))) : rest / 2;
      split_reference(v, id, lb, nl, scene_box, out);
      split_reference(v, id, rb, rest - nl, scene_box, out);
      return;
    }
  }
  PrimRef r;
  r.lo = box.lo;
  r.hi = box.hi;
  r.c = 0.5f * r.lo + 0.5f * r.hi;
  r.id = id;
  out.push_back(r);
}

/// Replaces the first nt triangle references by their fragments; budget = extra references as a
/// fraction of nt.
void presplit_triangles(const Scene& scene, std::vector<PrimRef>& refs, size_t nt, double budget) {
  if (nt == 0 || !(budget > 0)) return;
  Bounds3 scene_box;
  for (size_t k = 0; k < nt; ++k) {
    scene_box.grow(refs[k].lo);
    scene_box.grow(refs[k].hi);
  }
  // Priority: the box area the triangle wastes, to the power 1/4 (Karras & Aila, eq. 1).
  std::vector<double> pri(nt);
  double total = 0;
  for (size_t k = 0; k < nt; ++k) {
    Vec3 a, b, c;
    scene.tris.corners(refs[k].id, a, b, c);
    const glm::dvec3 e1 = glm::dvec3(b) - glm::dvec3(a), e2 = glm::dvec3(c) - glm::dvec3(a);
    const double tri_area = 0.5 * glm::length(glm::cross(e1, e2));
    Bounds3 bb;
    bb.lo = refs[k].lo;
    bb.hi = refs[k].hi;
    const double waste = std::max(0.0, half_area_d(bb) - tri_area);
    pri[k] = std::isfinite(waste) ? std::pow(waste, 0.25) : 0.0;
    total += pri[k];
  }
  if (!(total > 0)) return;
  // The scale whose rounded-down split counts use the budget (bisection on the count).
  const double want = budget * double(nt);
  auto used = [&](double sc) {
    double u = 0;
    for (size_t k = 0; k < nt; ++k) u += std::min(64.0, std::floor(sc * pri[k]));
    return u;
  };
  double lo_s = 0, hi_s = want / total;
  while (used(hi_s) < want && hi_s < 1e30) hi_s *= 2;
  for (int it = 0; it < 24; ++it) {
    const double mid = 0.5 * (lo_s + hi_s);
    (used(mid) <= want ? lo_s : hi_s) = mid;
  }
  const double scale = lo_s;
  std::vector<PrimRef> out;
  out.reserve(size_t(double(nt) * (1.0 + budget)) + 16 + (refs.size() - nt));
  for (size_t k = 0; k < nt; ++k) {
    const int count = int(std::min(64.0, std::floor(scale * pri[k])));
    if (count == 0) {
      out.push_back(refs[k]);
      continue;
    }
    Vec3 v[3];
    scene.tris.corners(refs[k].id, v[0], v[1], v[2]);
    Bounds3 bb;
    bb.lo = refs[k].lo;
    bb.hi = refs[k].hi;
    split_reference(v, refs[k].id, bb, count, scene_box, out);
  }
  out.insert(out.end(), refs.begin() + long(nt), refs.end());
  refs.swap(out);
}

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
  presplit_triangles(scene, refs, nt, opt.split_budget);
  bvh.stats.split_refs = refs.size() - bvh.stats.primitives;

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
    tris.erase(std::unique(tris.begin(), tris.end()), tris.end());  // fragments of one triangle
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
  // Pre-split trees: a triangle may sit in several leaves, each box holding a part of it; every
  // vertex must then lie in the box of a leaf that holds the triangle.
  const bool split = bvh.stats.split_refs > 0;
  std::vector<uint8_t> covered(split ? nt : 0, 0);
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
          if (split) {
            const bool overlaps = b.lo.x <= hi.x && b.lo.y <= hi.y && b.lo.z <= hi.z && b.hi.x >= lo.x && b.hi.y >= lo.y && b.hi.z >= lo.z;
            if (!overlaps) { err = "a box holds triangle " + std::to_string(t) + " but misses it"; return; }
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

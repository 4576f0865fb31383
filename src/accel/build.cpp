// Binned SAH build (Wald 2007, "On fast Construction of SAH-based Bounding Volume Hierarchies"),
// splitting each node's references until it has kNodeWidth children (two rounds for 4, three for
// 8), largest child first, so the wide tree comes out directly without a binary intermediate;
// where object splits leave children that overlap, binned spatial splits (Stich et al. 2009) may
// cut triangle references instead. Ranges of up to 4 references are split further where that is
// cheaper for rays that start inside the scene (Builder::interior_cost: the SAH with a box's
// volume term, BuildOptions::interior_leaf_splits), and the split search bins by primitive size
// too (BuildOptions::size_splits). Subtrees above a size threshold are TBB tasks, and ranges of
// 16384 references or more bin in parallel chunks (bin_chunks); the tasks' output is appended in a
// fixed order and merged bins equal the serial ones, so the tree does not depend on the thread
// count.
#include "accel/build_parts.hpp"
#include "accel/bvh.hpp"
#include "accel/huge_pages.hpp"
#include "accel/intersect.hpp"
#include "accel/validate.hpp"
#include "core/counters.hpp"
#include "core/simd.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstring>
#include <functional>
#include <stdexcept>

namespace pt {

namespace {
using namespace bvh_build;

class Builder {
 public:
  Builder(const Scene& scene, const BuildOptions& opt, const Bounds3& root) : scene_(scene), opt_(opt), root_area_(half_area(root)) {
    const double v = volume_d(root);
    chord_ = root_area_ > 0 && v > 0 ? 2.0 * v / root_area_ : 0.0;  // 4V / S, S = 2 * half area
    root_cost_ = interior_cost(root);
  }

  /// The chance that an interior ray segment overlaps box b, up to a common factor (see
  /// BuildOptions::interior_leaf_splits); a flat box (one wall) costs its area, a box around
  /// several walls also its volume.
  double interior_cost(const Bounds3& b) const { return half_area(b) + (chord_ > 0 ? 2.0 * volume_d(b) / chord_ : 0.0); }

  /// The cheapest grouping of a small range (2..4 references) into 2..max_groups leaves, over every
  /// set partition (restricted growth strings: 15 for 4 references), by interior_cost; returns the
  /// number of groups and each reference's group, or 0 when no grouping costs less than limit.
  int best_grouping(const Range& r, int max_groups, double limit, int group[4]) const {
    const int n = int(r.size());
    if (!opt_.interior_leaf_splits || n < 2 || n > 4) return 0;
    // The cost of every subset of the references (bit i: reference i), once, each box grown from
    // the subset without its lowest reference: a partition's cost is the sum of its blocks'.
    Bounds3 box[16];
    double subset_cost[16];
    for (uint32_t m = 1; m < (1u << n); ++m) {
      const PrimRef& p = r.refs[__builtin_ctz(m)];
      box[m] = box[m & (m - 1)];
      box[m].grow(Bounds3{p.lo, p.hi});
      subset_cost[m] = interior_cost(box[m]);
    }
    double best = limit;
    int best_k = 0;
    for (const SetPartition& part : set_partitions(n)) {
      if (part.k > max_groups) continue;
      double cost = 0.0;
      for (int g = 0; g < part.k; ++g) cost += subset_cost[part.block[g]];
      if (cost < best) {
        best = cost;
        best_k = part.k;
        for (int i = 0; i < n; ++i) group[i] = part.group[i];
      }
    }
    return best_k;
  }
  /// Merges one pair of small kids (together at most max_leaf references) whose joint box costs
  /// no more than the dearer of their own (within 1e-3: one box holds the other up to rounding),
  /// into the first; the last kid takes the second's place. Returns whether it merged.
  bool merge_contained(Range* kids, int& nk) const {
    for (int i = 0; i < nk; ++i)
      for (int j = i + 1; j < nk; ++j) {
        if (kids[i].size() + kids[j].size() > uint32_t(opt_.max_leaf)) continue;
        Bounds3 u = kids[i].box;
        u.grow(kids[j].box);
        if (interior_cost(u) > 1.001 * std::max(interior_cost(kids[i].box), interior_cost(kids[j].box))) continue;
        kids[i].refs.insert(kids[i].refs.end(), kids[j].refs.begin(), kids[j].refs.end());
        finish_range(kids[i]);
        if (j != nk - 1) kids[j] = std::move(kids[nk - 1]);
        --nk;
        return true;
      }
    return false;
  }
  /// Splits kids (nk of them) until a node's kNodeWidth slots are used or no split pays, the
  /// largest box first. A small range (max_leaf references or fewer) takes free slots only where
  /// it costs less as two to four leaves (at most one more than the slots left) than as one: a
  /// room's walls mixed two to a range by the object split pay only as four leaves. Small kids
  /// whose joint box costs no more than either's (one wall's two triangles split apart) are then
  /// merged, and the freed slot goes back to the fill (a few rounds at most).
  void fill_slots(Range* kids, int& nk, int depth) {
    // Each small kid's grouping, and the most groups it was searched for: still the answer while
    // the kid is unchanged and no more groups are allowed (a best partition of k groups is also
    // the best of those with fewer, when k is among them).
    int cut[kNodeWidth][4], cut_k[kNodeWidth], searched_for[kNodeWidth] = {};
    for (int round = 0; round < 4; ++round) {
      while (nk < kNodeWidth) {
        const int max_groups = std::min(4, kNodeWidth - nk + 1);
        int pick = -1;
        double best = -1;
        for (int i = 0; i < nk; ++i) {
          if (kids[i].size() <= uint32_t(opt_.max_leaf)) {
            if (searched_for[i] < max_groups || cut_k[i] > max_groups) {
              cut_k[i] = best_grouping(kids[i], max_groups, interior_cost(kids[i].box), cut[i]);
              searched_for[i] = max_groups;
            }
            if (cut_k[i] == 0) continue;
          }
          const double a = half_area(kids[i].box);
          // Largest box first; equal boxes (identical or zero-area input): the largest range.
          if (a > best || (a == best && pick >= 0 && kids[i].size() > kids[pick].size())) {
            best = a;
            pick = i;
          }
        }
        if (pick < 0) break;
        Range parts[4];
        int k = 2;
        if (kids[pick].size() <= uint32_t(opt_.max_leaf)) {
          k = cut_k[pick];
          take_groups(kids[pick], cut[pick], k, parts);
        } else {
          split(kids[pick], depth, parts[0], parts[1]);
        }
        kids[pick] = std::move(parts[0]);
        searched_for[pick] = 0;
        for (int g = 1; g < k; ++g) {
          searched_for[nk] = 0;
          kids[nk++] = std::move(parts[g]);
        }
      }
      if (!merge_contained(kids, nk)) break;
      std::fill(searched_for, searched_for + nk, 0);  // kids moved (merges are rare)
    }
  }
  /// A small range's references, k groups, into out[0..k) (small ranges are never split spatially:
  /// no budget).
  static void take_groups(const Range& r, const int* group, int k, Range* out) {
    for (int g = 0; g < k; ++g) out[g].refs.clear();
    for (uint32_t i = 0; i < r.size(); ++i) out[group[i]].refs.push_back(r.refs[i]);
    for (int g = 0; g < k; ++g) finish_range(out[g]);
  }

  /// Split r in two; always succeeds for r.size() >= 2 (falls back to the object median).
  void split(Range& r, int depth, Range& left, Range& right) {
    if (opt_.method != SplitMethod::Sah) return simple_split(r, left, right);
    // Fewer bins for small ranges, as Embree's binned builder (heuristic_binning.h: 4 + 0.05 n).
    const int nb = std::max(2, std::min(opt_.bins, 4 + int(r.size() / 20)));
    int best_axis = -1, best_bin = -1;
    double best_cost = std::numeric_limits<double>::infinity();
    uint32_t best_imbalance = 0xffffffffu;
    Bounds3 best_lbox, best_rbox;
    const bool sah = depth < kSahDepth;
    auto& refs = r.refs;
    // Keys: the centroid's x, y, z, and (axis 3) the reference's size, where sizes in the range
    // differ by more than kSizeSpread (2^8 in area): big primitives (a room's walls) around small
    // ones (the mesh inside) share centroids with them, so no centroid plane separates the two.
    const bool by_size = opt_.size_splits && r.size_hi - r.size_lo > kSizeSpread;
    auto key_lo = [&](int axis) { return axis < 3 ? double(r.cbox.lo[axis]) : double(r.size_lo); };
    auto key_ext = [&](int axis) { return axis < 3 ? double(r.cbox.hi[axis]) - r.cbox.lo[axis] : double(r.size_hi) - r.size_lo; };
    auto key = [](const PrimRef& p, int axis) { return axis < 3 ? p.c[axis] : p.size; };
    alignas(16) float lo[4] = {0, 0, 0, 0}, scale[4] = {0, 0, 0, 0};  // object_bin's, per key axis
    bool live[4] = {false, false, false, false};
    if (sah) {
      // All axes binned in one pass over the references.
      const int axes = by_size ? 4 : 3;
      for (int axis = 0; axis < axes; ++axis) {
        lo[axis] = float(key_lo(axis));
        const double ext = key_ext(axis);
        live[axis] = ext > 0;
        scale[axis] = live[axis] ? float(std::min(nb / ext, kMaxBinScale)) : 0.f;
      }
      const vfloat4 lo4 = vfloat4::load_aligned(lo), scale4 = vfloat4::load_aligned(scale);
      using vint4 = xsimd::batch<int32_t, vfloat4::arch_type>;
      const vint4 last(nb - 1);
      auto bin = [&](ObjectBins& out, size_t begin, size_t end) {
        alignas(16) int32_t b[4];
        for (size_t i = begin; i < end; ++i) {
          const PrimRef& p = refs[i];
          const vfloat4 keys = vfloat4::load_unaligned(&p.c.x);  // c.x c.y c.z size
          xsimd::min(xsimd::batch_cast<int32_t>((keys - lo4) * scale4), last).store_aligned(b);
          // Lane 3 of each load is the next field (hi.x, c.x): bins keep lanes 0-2 only.
          const vfloat4 plo = vfloat4::load_unaligned(&p.lo.x), phi = vfloat4::load_unaligned(&p.hi.x);
          for (int axis = 0; axis < axes; ++axis) {
            out.lo[axis][b[axis]] = xsimd::min(out.lo[axis][b[axis]], plo);
            out.hi[axis][b[axis]] = xsimd::max(out.hi[axis][b[axis]], phi);
            ++out.count[axis][b[axis]];
          }
        }
      };
      const ObjectBins bins = bin_chunks(refs.size(), ObjectBins(nb), bin);
      for (int axis = 0; axis < axes; ++axis) {
        if (!live[axis]) continue;
        Bounds3 boxes[64];
        for (int b = 0; b < nb; ++b) boxes[b] = bins.box(axis, b);
        sah_sweep(nb, boxes, bins.count[axis], bins.count[axis],
                  [&](int b, double cost, uint32_t nl, uint32_t nr, const Bounds3& lbox, const Bounds3& rbox) {
                    // Equal costs (zero-area boxes make every split cost 0): take the most balanced one, so
                    // degenerate input still gets a shallow tree.
                    const uint32_t imbalance = nl > nr ? nl - nr : nr - nl;
                    if (cost < best_cost || (cost == best_cost && imbalance < best_imbalance)) {
                      best_imbalance = imbalance;
                      best_cost = cost;
                      best_axis = axis;
                      best_bin = b;
                      best_lbox = lbox;
                      best_rbox = rbox;
                    }
                  });
      }
    }
    // Spatial split when the object split's children overlap by more than alpha of the root's
    // area (Stich et al. 2009, sec. 4.5) and it is cheaper. Ours also skips overlaps thinner than
    // one spatial bin along the split axis (no binned plane can remove them): meshes of small
    // triangles then cost no spatial search.
    if (sah && opt_.spatial_splits && r.budget > 0 && best_axis >= 0) {
      const Bounds3 overlap = intersect_boxes(best_lbox, best_rbox);
      const Vec3 oe = overlap.extent();
      const int ta = best_axis < 3 ? best_axis : (oe.x >= oe.y && oe.x >= oe.z ? 0 : (oe.y >= oe.z ? 1 : 2));
      const double thick = double(overlap.hi[ta]) - overlap.lo[ta];
      const double node_ext = double(r.box.hi[ta]) - r.box.lo[ta];
      if (half_area(overlap) > opt_.spatial_alpha * root_area_ && thick * opt_.spatial_bins > node_ext &&
          spatial_split(r, best_cost, left, right))
        return;
    }
    uint32_t mid;
    if (best_axis >= 0) {
      const int axis = best_axis, bin = best_bin;
      auto it = std::partition(refs.begin(), refs.end(),
                               [&](const PrimRef& p) { return object_bin(key(p, axis), lo[axis], scale[axis], nb) <= bin; });
      mid = uint32_t(it - refs.begin());
    } else {
      mid = r.size() / 2;
    }
    split_at(r, mid, left, right);
  }

  /// r's references [0, mid) to left (r's vector moves there: r is left empty), the rest to right;
  /// when mid leaves a side empty (identical centroids, a failed partition, or --accel median), the
  /// object median along the widest axis.
  void split_at(Range& r, uint32_t mid, Range& left, Range& right) {
    auto& refs = r.refs;
    if (mid == 0 || mid == r.size()) {
      Vec3 e = r.cbox.extent();
      int axis = (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
      mid = r.size() / 2;
      std::nth_element(refs.begin(), refs.begin() + mid, refs.end(), [axis](const PrimRef& a, const PrimRef& b) {
        return a.c[axis] < b.c[axis] || (a.c[axis] == b.c[axis] && a.id < b.id);
      });
    }
    // One copy, of the right part: r's vector becomes left's.
    const size_t parent_size = refs.size();
    right.refs.assign(refs.begin() + mid, refs.end());
    refs.resize(mid);
    left.refs = std::move(refs);
    finish_range(left);
    finish_range(right);
    share_budget(parent_size, r.budget, left, right);
  }

  /// --accel median / mean: the object median along the widest centroid axis, or a plane at the
  /// centroids' mean along the axis where they vary most (the object median when that leaves a
  /// side empty).
  void simple_split(Range& r, Range& left, Range& right) {
    auto& refs = r.refs;
    uint32_t mid = 0;
    if (opt_.method == SplitMethod::Mean) {
      int axis = 0;
      double mean[3] = {0, 0, 0}, sq[3] = {0, 0, 0};
      for (const PrimRef& p : refs)
        for (int a = 0; a < 3; ++a) {
          mean[a] += p.c[a];
          sq[a] += double(p.c[a]) * p.c[a];
        }
      const double n = double(refs.size());
      double best = -1;
      for (int a = 0; a < 3; ++a) {
        const double var = sq[a] / n - (mean[a] / n) * (mean[a] / n);
        if (var > best) {
          best = var;
          axis = a;
        }
      }
      const float plane = float(mean[axis] / n);
      mid = uint32_t(std::partition(refs.begin(), refs.end(), [&](const PrimRef& p) { return p.c[axis] < plane; }) - refs.begin());
    }
    split_at(r, mid, left, right);
  }

  ChildRef build(Range& r, int depth, Subtree& out) {
    if (depth >= kMaxDepth) throw std::logic_error("BVH build: depth " + std::to_string(depth) + " despite median splits");
    Range kids[kNodeWidth];
    int nk = 1;
    if (r.size() <= uint32_t(opt_.max_leaf)) {
      // A node of its own when the groups cost less than the leaf with the node's test added.
      int group[4];
      const double leaf = interior_cost(r.box);
      nk = best_grouping(r, 4, leaf - opt_.node_cost * leaf - opt_.min_group_gain * root_cost_, group);
      if (nk > 0)
        take_groups(r, group, nk, kids);
      else if (depth > 0)
        return make_leaf(r, out);
      // The root is a node even over one leaf: its box test is what turns away the rays that miss
      // the whole tree (camera rays past a camera-only light quad), which a leaf root would test.
      else
        kids[nk++] = std::move(r);
    } else {
      kids[0] = std::move(r);
    }
    fill_slots(kids, nk, depth);
    // Every split leaves references on both sides (split() falls back to the object median), and
    // spatial splits consume a finite budget, so the recursion ends.
    const uint32_t node_index = uint32_t(out.nodes.size());
    out.nodes.emplace_back();
    std::memset(static_cast<void*>(&out.nodes.back()), 0, sizeof(WideNode));  // padding too (width 4): trees compare bytewise
    ChildRef refs[kNodeWidth];
    for (ChildRef& c : refs) c = kEmptyChild;
    Bounds3 boxes[kNodeWidth];
    for (int i = 0; i < nk; ++i) boxes[i] = kids[i].box;
    Subtree subs[kNodeWidth];
    bool parallel[kNodeWidth] = {};
    tbb::task_group tg;
    for (int i = 0; i < nk; ++i) {
      if (kids[i].size() > opt_.parallel_threshold) {
        parallel[i] = true;
        tg.run([this, &kids, &subs, &refs, i, depth] {
          subs[i].reserve_for(kids[i].size());
          refs[i] = build(kids[i], depth + 1, subs[i]);
        });
      }
    }
    for (int i = 0; i < nk; ++i)
      if (!parallel[i]) refs[i] = build(kids[i], depth + 1, out);
    tg.wait();
    for (int i = 0; i < nk; ++i)
      if (parallel[i]) refs[i] = append(out, std::move(subs[i]), refs[i]);
    WideNode& node = out.nodes[node_index];
    // Lanes hold the kids largest box first (ties: the kids' order): the order of the any-hit
    // walks that take lane order (Accel's order probe), in which a large box is the likelier
    // occluder. Walks that order by distance see it only in ties and in the pushes of four or more.
    int kid_at[kNodeWidth];
    for (int i = 0; i < kNodeWidth; ++i) kid_at[i] = i;
    std::stable_sort(kid_at, kid_at + nk, [&](int a, int b) { return half_area(boxes[a]) > half_area(boxes[b]); });
    for (int i = 0; i < kNodeWidth; ++i) {
      const bool used = i < nk;
      const int k = used ? kid_at[i] : 0;
      const Bounds3& b = boxes[k];
      node.bounds[0][i] = used ? b.lo.x : kInf;
      node.bounds[1][i] = used ? b.hi.x : -kInf;
      node.bounds[2][i] = used ? b.lo.y : kInf;
      node.bounds[3][i] = used ? b.hi.y : -kInf;
      node.bounds[4][i] = used ? b.lo.z : kInf;
      node.bounds[5][i] = used ? b.hi.z : -kInf;
      node.child[i] = used ? refs[k] : kEmptyChild;
    }
    return ref::make_node(node_index);
  }

  /// Append a subtree built on its own, shifting its local references.
  static ChildRef append(Subtree& out, Subtree&& sub, ChildRef root) {
    const uint32_t noff = uint32_t(out.nodes.size()), loff = uint32_t(out.leaf_spans.size()), ioff = uint32_t(out.leaf_ids.size());
    auto shift = [&](ChildRef c) {
      if (c == kEmptyChild) return c;
      return ref::is_leaf(c) ? ref::make_leaf(ref::record(c) + loff) : ref::make_node(ref::node(c) + noff);
    };
    for (WideNode& n : sub.nodes) {
      for (auto& c : n.child) c = shift(c);
      out.nodes.push_back(n);  // within reserve_for's room unless spatial splits went past it
    }
    for (auto& sp : sub.leaf_spans) out.leaf_spans.emplace_back(sp.first + ioff, sp.second + ioff);
    out.leaf_ids.insert(out.leaf_ids.end(), sub.leaf_ids.begin(), sub.leaf_ids.end());
    return shift(root);
  }

 private:
  ChildRef make_leaf(const Range& r, Subtree& out) {
    const uint32_t first = uint32_t(out.leaf_ids.size());
    for (const PrimRef& p : r.refs) out.leaf_ids.push_back(p.id);
    out.leaf_spans.emplace_back(first, uint32_t(out.leaf_ids.size()));
    return ref::make_leaf(uint32_t(out.leaf_spans.size() - 1));
  }

  /// Children inherit the unused spatial-split budget in proportion to their sizes.
  static void share_budget(size_t parent_size, size_t parent_budget, Range& left, Range& right) {
    const size_t used = left.refs.size() + right.refs.size() - parent_size;
    const size_t rest = parent_budget > used ? parent_budget - used : 0;
    const size_t total = left.refs.size() + right.refs.size();
    left.budget = total ? size_t(double(rest) * double(left.refs.size()) / double(total)) : 0;
    right.budget = rest - left.budget;
  }

  /// Binned spatial split (Stich et al. 2009, sec. 4.2-4.3): references chopped into the bins they
  /// span; on success left/right get the split reference lists.
  bool spatial_split(Range& r, double object_cost, Range& left, Range& right) {
    const int nb = std::min(opt_.bins, opt_.spatial_bins);
    double best_cost = object_cost;
    int best_axis = -1;
    float best_plane = 0.f;
    RefVec& refs = r.refs;
    for (int axis = 0; axis < 3; ++axis) {
      const float lo = r.box.lo[axis];
      const double ext = double(r.box.hi[axis]) - lo;
      if (!(ext > 0)) continue;
      float planes[64];
      for (int b = 0; b < nb - 1; ++b) planes[b] = float(lo + ext * double(b + 1) / nb);
      const float scale = float(nb / ext);
      auto bin_of = [&](float x) {
        // A first guess in float (clamped before the conversion); the loops below make it exact.
        int b = int(std::min(std::max((x - lo) * scale, 0.f), float(nb - 1)));
        // Make the bin agree with the float planes: x in bin b means planes[b-1] <= x < planes[b].
        while (b > 0 && x < planes[b - 1]) --b;
        while (b < nb - 1 && x >= planes[b]) ++b;
        return b;
      };
      auto bin = [&](SpatialBins& out, size_t begin, size_t end) {
        Bounds3 frag[64];
        for (size_t i = begin; i < end; ++i) {
          const PrimRef& p = refs[i];
          const int b0 = bin_of(p.lo[axis]);
          int b1 = bin_of(p.hi[axis]);
          if (b1 > b0 && p.hi[axis] == planes[b1 - 1]) --b1;  // touches the plane only
          ++out.enter[b0];
          ++out.exit[b1];
          if (b0 == b1 || PrimId{p.id}.is_sphere()) {
            // Spheres are not split: their whole box counts in the bins they span.
            for (int b = b0; b <= b1; ++b) out.box[b].grow(Bounds3{p.lo, p.hi});
            continue;
          }
          Vec3 v[3];
          scene_.tris.corners(p.id, v[0], v[1], v[2]);
          bin_fragments(v, p, axis, planes, b0, b1, bin_of, out.box, frag);
        }
      };
      const SpatialBins bins = bin_chunks(refs.size(), SpatialBins(), bin);
      sah_sweep(nb, bins.box, bins.enter, bins.exit, [&](int b, double cost, uint32_t, uint32_t, const Bounds3&, const Bounds3&) {
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = axis;
          best_plane = planes[b];
        }
      });
    }
    if (best_axis < 0) return false;
    const int axis = best_axis;
    const float plane = best_plane;
    left.refs.clear();
    right.refs.clear();
    size_t added = 0;
    for (const PrimRef& p : refs) {
      if (p.hi[axis] <= plane) {
        left.refs.push_back(p);
        continue;
      }
      if (p.lo[axis] >= plane) {
        right.refs.push_back(p);
        continue;
      }
      if (PrimId{p.id}.is_sphere()) {
        (p.c[axis] < plane ? left : right).refs.push_back(p);
        continue;
      }
      Vec3 v[3];
      scene_.tris.corners(p.id, v[0], v[1], v[2]);
      Bounds3 lb, rb;
      split_triangle_ref(v, p, axis, plane, lb, rb);
      if (lb.valid() && rb.valid()) {
        left.refs.push_back(make_ref(lb, p.id));
        right.refs.push_back(make_ref(rb, p.id));
        ++added;
      } else if (lb.valid()) {
        left.refs.push_back(make_ref(lb, p.id));
      } else {
        right.refs.push_back(make_ref(rb.valid() ? rb : Bounds3{p.lo, p.hi}, p.id));
      }
    }
    if (left.refs.empty() || right.refs.empty() || added > r.budget) {
      left.refs.clear();
      right.refs.clear();
      return false;
    }
    finish_range(left);
    finish_range(right);
    share_budget(r.refs.size(), r.budget, left, right);
    return true;
  }

  const Scene& scene_;
  BuildOptions opt_;
  double root_area_;
  double chord_ = 0.0;      ///< the root box's mean chord length (interior_cost)
  double root_cost_ = 0.0;  ///< interior_cost of the root box
};

}  // namespace

Bvh build_bvh(const Scene& scene, const BuildOptions& opt_in, const std::vector<uint8_t>* tri_mask) {
  auto t0 = std::chrono::steady_clock::now();
  BuildOptions opt = opt_in;
  opt.bins = std::max(2, std::min(64, opt.bins));
  opt.max_leaf = std::max(1, std::min(4, opt.max_leaf));
  if (opt.method != SplitMethod::Sah) opt.spatial_splits = opt.interior_leaf_splits = opt.size_splits = false;
  Bvh bvh;
  const size_t ns = opt.spheres ? scene.spheres.size() : 0;
  std::vector<uint32_t> tri_ids;
  tri_ids.reserve(scene.tris.size());
  for (size_t i = 0; i < scene.tris.size(); ++i)
    if (!tri_mask || (*tri_mask)[i]) tri_ids.push_back(uint32_t(i));
  const size_t nt = tri_ids.size();
  bvh.has_tris = nt > 0;
  bvh.has_spheres = ns > 0;
  Range all;
  RefVec& refs = all.refs;
  refs.resize(nt + ns);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 4096), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t k = range.begin(); k != range.end(); ++k) {
      const uint32_t i = tri_ids[k];
      Vec3 a, b, c;
      scene.tris.corners(i, a, b, c);
      refs[k] = make_ref(Bounds3{glm::min(a, glm::min(b, c)), glm::max(a, glm::max(b, c))}, uint32_t(i));
    }
  });
  for (size_t i = 0; i < ns; ++i) {
    Vec3 c = scene.spheres.center(i);
    float rad = scene.spheres.r[i];
    // Conservative: the float sums may round inward.
    PrimRef& r = refs[nt + i] = make_ref(Bounds3{Vec3(next_float_down(c.x - rad), next_float_down(c.y - rad), next_float_down(c.z - rad)),
                                                 Vec3(next_float_up(c.x + rad), next_float_up(c.y + rad), next_float_up(c.z + rad))},
                                         PrimId::sphere(uint32_t(i)).bits);
    r.c = c;
  }
  bvh.stats.primitives = refs.size();
  if (refs.empty()) return bvh;
  finish_range(all);
  all.budget = opt.spatial_splits ? size_t(std::max(0.0, opt.split_budget) * double(nt)) : 0;
  bvh.bounds = all.box;

  Builder builder(scene, opt, all.box);
  Subtree tree;
  tree.reserve_for(all.refs.size() + all.budget);
  bvh.root = builder.build(all, 0, tree);

  // Leaf packs: triangles in Tri4 packs, spheres listed after them. First each leaf's triangles
  // (deduplicated: fragments of one triangle) and records, then the packs, written straight into
  // the tree's storage.
  bvh.leaves.reserve(tree.leaf_spans.size());
  std::vector<uint32_t> leaf_pack;  // each leaf's first pack, by index (set_nodes makes it a reference)
  leaf_pack.reserve(tree.leaf_spans.size());
  size_t leaf_refs = 0, npacks = 0;
  for (auto& span : tree.leaf_spans) {
    LeafRecord rec;
    leaf_pack.push_back(uint32_t(npacks));
    rec.sph_first = uint32_t(bvh.sphere_order.size());
    uint32_t* ids = tree.leaf_ids.data();
    uint32_t end = span.first;
    for (uint32_t i = span.first; i < span.second; ++i) {
      const uint32_t id = ids[i];
      if (PrimId{id}.is_sphere())
        bvh.sphere_order.push_back(PrimId{id}.index());
      else
        ids[end++] = id;
    }
    std::sort(ids + span.first, ids + end);
    span.second = uint32_t(std::unique(ids + span.first, ids + end) - ids);
    const uint32_t nt_leaf = span.second - span.first;
    leaf_refs += nt_leaf;
    rec.tri_count = uint16_t((nt_leaf + 3) / 4);
    npacks += rec.tri_count;
    rec.sph_count = uint16_t(bvh.sphere_order.size() - rec.sph_first);
    bvh.leaves.push_back(rec);
  }
  bvh.stats.split_refs = leaf_refs - nt;
  // Triangle-only trees: leaves of 1 to 4 triangles, each a run of lanes in a pack it shares with
  // its siblings.
  const bool share = bvh.leaves_are_packs();
  std::vector<uint8_t> leaf_lane(share ? tree.leaf_spans.size() : 0), pack_fill;
  if (share) npacks = share_packs(tree, leaf_pack, leaf_lane, pack_fill);
  const Span<Tri4> packs = bvh.allocate(tree.nodes.size(), npacks);
  auto put = [&](Tri4& out, int lane, uint32_t t, bool used) {
    Vec3 v[3];
    scene.tris.corners(t, v[0], v[1], v[2]);
    for (int vi = 0; vi < 3; ++vi)
      for (int ax = 0; ax < 3; ++ax) out.v[vi][ax][lane] = v[vi][ax];
    out.prim[lane] = used ? t : kNoHit;
  };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, tree.leaf_spans.size(), 4096), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t l = range.begin(); l != range.end(); ++l) {
      const auto& span = tree.leaf_spans[l];
      const uint32_t* tris = tree.leaf_ids.data() + span.first;
      const uint32_t count = span.second - span.first;
      Tri4* out = packs.begin() + leaf_pack[l];
      if (share) {
        for (uint32_t k = 0; k < count; ++k) put(*out, leaf_lane[l] + int(k), tris[k], true);
        continue;
      }
      for (uint32_t k = 0; k < count; k += 4, ++out)
        for (int lane = 0; lane < 4; ++lane) put(*out, lane, tris[k + lane < count ? k + lane : k], k + lane < count);
    }
  });
  std::vector<ChildRef> pack_leaves;
  if (share) {
    // Lanes no leaf took repeat lane 0 (written above: every pack's first leaf starts there).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, npacks, 4096), [&](const tbb::blocked_range<size_t>& range) {
      for (size_t j = range.begin(); j != range.end(); ++j)
        for (int lane = pack_fill[j]; lane < 4; ++lane) put(packs[j], lane, packs[j].prim[0], false);
    });
    pack_leaves.resize(tree.leaf_spans.size());
    for (size_t l = 0; l < pack_leaves.size(); ++l)
      pack_leaves[l] = ref::make_pack_leaf(bvh.pack_ref(leaf_pack[l]), leaf_lane[l], tree.leaf_spans[l].second - tree.leaf_spans[l].first);
  }
  bvh.set_nodes(Span<const WideNode>{tree.nodes.data(), tree.nodes.size()}, leaf_pack, pack_leaves);

  measure_tree(bvh);
  BuildStats& st = bvh.stats;
  st.seconds = seconds_since(t0);
  return bvh;
}

}  // namespace pt

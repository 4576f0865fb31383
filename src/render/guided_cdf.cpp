#include "render/guided_cdf.hpp"

#include <algorithm>

namespace pt {

namespace {
/// The last i in [0, n] with cdf[i] <= u (std::upper_bound's answer over the n + 1 entries, less
/// one), searched in cdf[guide[g], guide[g + 1]] for g = floor(u G): the first entry above u lies
/// in (guide[g], guide[g + 1] + 1]. The whole array when rounding put u outside that range.
int last_at_most(const float* cdf, int n, const uint32_t* guide, int G, float u) {
  const int g = std::clamp(int(u * float(G)), 0, G - 1);
  int lo = int(guide[g]), end = int(guide[g + 1]) + 1;  // [lo, end), end <= n + 1
  if (!(cdf[lo] <= u) || (end <= n && !(cdf[end] > u))) lo = 0, end = n + 1;
  return int(std::upper_bound(cdf + lo, cdf + end, u) - cdf) - 1;
}

}  // namespace

/// Index i with cdf[i] <= u < cdf[i + 1] among n cells whose width is positive, and u's place in it.
int find_cell(const float* cdf, int n, const uint32_t* guide, int G, float u, float& t) {
  int i = std::clamp(last_at_most(cdf, n, guide, G, u), 0, n - 1);
  while (i > 0 && !(cdf[i + 1] > cdf[i])) --i;  // u on a zero-width cell's edge: take a live one
  const float width = cdf[i + 1] - cdf[i];
  t = width > 0.f ? std::clamp((u - cdf[i]) / width, 0.f, 1.f) : 0.5f;
  return i;
}

void normalize_cdf(float* cdf, int n, double total) {
  for (int i = 1; i <= n; ++i) cdf[i] = total > 0 ? float(double(cdf[i]) / total) : float(i) / float(n);
  cdf[n] = 1.f;
}

/// guide[g] for g in [0, G]: the last cell i with cdf[i] <= g / G. Returns the halvings that
/// narrow the widest search range [guide[g], guide[g + 1] + 1) to one entry.
int build_guide(const float* cdf, int n, int G, uint32_t* guide) {
  for (int g = 0; g <= G; ++g) {
    const float u = float(g) / float(G);
    const int i = int(std::upper_bound(cdf, cdf + n + 1, u) - cdf) - 1;
    guide[g] = uint32_t(std::clamp(i, 0, n));
  }
  int steps = 0;
  for (int g = 0; g < G; ++g) {
    int s = 0;
    for (uint32_t len = guide[g + 1] + 1 - guide[g]; len > 1; len -= len / 2) ++s;
    steps = std::max(steps, s);
  }
  return steps;
}

/// find_cell of lanes [0, m), m <= kCdfLanes, at once: lane l inverts the CDF at cdf + off[l] (n
/// cells, its guide table at guide + goff[l]) at u[l]. Each lane's guide range is halved `steps`
/// times, branch-free (a halving of a range of one entry keeps it); find_cell itself takes the few
/// lanes where rounding put u outside the range or the cell found has no width.
void find_cells(const float* __restrict cdf, const uint32_t* __restrict guide, const uint32_t* __restrict off,
                const uint32_t* __restrict goff, int n, int G, int steps, const float* __restrict u, size_t m, int* __restrict cell,
                float* __restrict t) {
  uint32_t base[kCdfLanes], len[kCdfLanes], bad[kCdfLanes];  // (32-bit flags: g++ mixes no 8-bit lanes with these)
  for (size_t l = 0; l < m; ++l) {
    const float* c = cdf + off[l];
    const uint32_t* gt = guide + goff[l];
    const int gi = int(u[l] * float(G));
    const int g = gi < 0 ? 0 : (gi > G - 1 ? G - 1 : gi);
    const uint32_t lo = gt[g], end = gt[g + 1] + 1;
    base[l] = lo;
    len[l] = end - lo;
    const bool lo_above = !(c[lo] <= u[l]);
    const bool end_at_most = (end <= uint32_t(n)) & !(c[end < uint32_t(n) ? end : uint32_t(n)] > u[l]);
    bad[l] = uint32_t(lo_above | end_at_most);
  }
  // `steps` is the widest range's count; a block whose ranges are all down to one entry stops
  // (the wide ranges lie where the CDF is flat, which few numbers fall in).
  for (int it = 0; it < steps; ++it) {
    uint32_t open = 0;
    for (size_t l = 0; l < m; ++l) {
      const uint32_t half = len[l] >> 1;
      base[l] = cdf[off[l] + base[l] + half] <= u[l] ? base[l] + half : base[l];
      len[l] -= half;
      open |= uint32_t(len[l] > 1);
    }
    if (!open) break;
  }
  for (size_t l = 0; l < m; ++l) {
    const float* c = cdf + off[l];
    const uint32_t i = base[l] < uint32_t(n - 1) ? base[l] : uint32_t(n - 1);
    const float width = c[i + 1] - c[i];
    bad[l] = bad[l] | uint32_t(!(width > 0.f));
    const float tl = (u[l] - c[i]) / width;
    cell[l] = int(i);
    t[l] = tl > 0.f ? (tl < 1.f ? tl : 1.f) : 0.f;
  }
  for (size_t l = 0; l < m; ++l)
    if (bad[l]) cell[l] = find_cell(cdf + off[l], n, guide + goff[l], G, u[l], t[l]);
}

GuidedCdf::GuidedCdf(std::vector<float> cdf) : cdf_(std::move(cdf)) {
  n_ = int(cdf_.size()) - 1;
  guide_.resize(cdf_.size());
  steps_ = build_guide(cdf_.data(), n_, n_, guide_.data());
}

void GuidedCdf::find(size_t m, const float* u, int* cell, float* t) const {
  const uint32_t zero[kCdfLanes] = {};
  for (size_t i0 = 0; i0 < m; i0 += kCdfLanes)
    find_cells(cdf_.data(), guide_.data(), zero, zero, n_, n_, steps_, u + i0, std::min(kCdfLanes, m - i0), cell + i0, t + i0);
}

void GuidedCdf::find(size_t m, const float* u, int* cell) const {
  for (size_t i0 = 0; i0 < m; i0 += kCdfLanes) {
    float t[kCdfLanes];
    find(std::min(kCdfLanes, m - i0), u + i0, cell + i0, t);
  }
}

}  // namespace pt

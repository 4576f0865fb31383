#include "render/stages.hpp"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace pt {

void adaptive_stage(const Film& film, const RenderSettings& s, std::vector<uint32_t>& pixels) {
  size_t kept = 0;
  for (uint32_t p : pixels)
    if (!pixel_finished(film, p, s)) pixels[kept++] = p;
  pixels.resize(kept);
}

void allocate_samples(const Film& film, const std::vector<uint8_t>& active, const std::vector<uint32_t>& taken, uint64_t budget,
                      uint32_t max_spp, std::vector<uint32_t>& target) {
  const size_t W = size_t(film.width), H = size_t(film.height), np = film.pixels();
  target.assign(taken.begin(), taken.end());
  if (np == 0) return;
  // Rows in parallel; every sum below is per row, then over the rows in order (the same result
  // whatever the thread count).
  auto rows = [&](auto&& f) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, H, 8), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t y = r.begin(); y != r.end(); ++y) f(y);
    });
  };
  // Each pixel's relMSE per sample, averaged over a 3x3 window (separable box sums): from a pilot
  // of a few samples one pixel's variance is too noisy to place samples by (3x3 beat 5x5 and no
  // window: docs/convergence.md).
  constexpr size_t R = 1;
  std::vector<float> e(np), cnt(np), he(np), hc(np), w(np, 0.f);
  rows([&](size_t y) {
    for (size_t p = y * W; p < (y + 1) * W; ++p) {
      const bool known = active[p] && film.n[p] >= 2;
      e[p] = known ? float(film.relative_variance(uint32_t(p))) : 0.f;
      cnt[p] = known ? 1.f : 0.f;
    }
  });
  rows([&](size_t y) {
    const size_t o = y * W;
    for (size_t x = 0; x < W; ++x) {
      float se = 0, sc = 0;
      for (size_t k = x >= R ? x - R : 0; k <= std::min(W - 1, x + R); ++k) {
        se += e[o + k];
        sc += cnt[o + k];
      }
      he[o + x] = se;
      hc[o + x] = sc;
    }
  });
  std::vector<double> row_e(H, 0.0);
  std::vector<uint64_t> row_n(H, 0);
  rows([&](size_t y) {
    const size_t k0 = y >= R ? y - R : 0, k1 = std::min(H - 1, y + R);
    for (size_t x = 0; x < W; ++x) {
      const size_t p = y * W + x;
      if (!active[p]) continue;
      float se = 0, sc = 0;
      for (size_t k = k0; k <= k1; ++k) {
        se += he[k * W + x];
        sc += hc[k * W + x];
      }
      w[p] = sc > 0.f ? se / sc : -1.f;  // -1: no estimate yet, the mean below
      if (sc > 0.f) {
        row_e[y] += w[p];
        ++row_n[y];
      }
    }
  });
  double esum = 0;
  uint64_t en = 0;
  for (size_t y = 0; y < H; ++y) {
    esum += row_e[y];
    en += row_n[y];
  }
  const float mean_e = en ? float(esum / double(en)) : 1.f;
  // Weights sqrt(e + kAllocateShrink * mean e): a pixel whose pilot saw no variance (it may only
  // have missed a rare path) still gets a share.
  const float shrink = kAllocateShrink * mean_e;
  std::vector<double> row_sum(H, 0.0);
  rows([&](size_t y) {
    double sum = 0;
    for (size_t p = y * W; p < (y + 1) * W; ++p)
      if (active[p]) {
        w[p] = std::sqrt(std::max((w[p] < 0.f ? mean_e : w[p]) + shrink, 1e-30f));
        sum += w[p];
      }
    row_sum[y] = sum;
  });
  double w_total = 0;
  for (double v : row_sum) w_total += v;
  // Samples placed for scale lambda: n_i = lambda w_i rounded to a multiple of kAllocateQuantum,
  // within [taken_i, max(max_spp, taken_i)] (0 for pixels outside the cell), in float rows the loop
  // vectorizes, counted exactly in integers.
  std::vector<float> lo_n(np), hi_n(np);
  rows([&](size_t y) {
    for (size_t p = y * W; p < (y + 1) * W; ++p) {
      lo_n[p] = active[p] ? float(taken[p]) : 0.f;
      hi_n[p] = active[p] ? float(std::max(max_spp, taken[p])) : 0.f;  // w[p] is 0 there already
    }
  });
  std::vector<uint64_t> row_placed(H, 0);
  const float q = float(kAllocateQuantum), iq = 1.f / q;
  // lambda w rounded to a multiple of the quantum, clamped (an infinite weight gets the cap).
  auto count = [q, iq](float l, float w, float lo, float hi) { return std::min(std::max(q * std::floor(l * w * iq + 0.5f), lo), hi); };
  auto place = [&](float l, bool write) {
    rows([&](size_t y) {
      uint64_t sum = 0;
      const float* __restrict wr = w.data() + y * W;
      const float* __restrict lr = lo_n.data() + y * W;
      const float* __restrict hr = hi_n.data() + y * W;
      for (size_t x = 0; x < W; ++x) sum += uint32_t(count(l, wr[x], lr[x], hr[x]));
      if (write)
        for (size_t x = 0; x < W; ++x) target[y * W + x] = uint32_t(count(l, wr[x], lr[x], hr[x]));
      row_placed[y] = sum;
    });
    uint64_t total = 0;
    for (uint64_t v : row_placed) total += v;
    return total;
  };
  if (place(0.f, false) >= budget) return;
  // Bracket the scale (budget / sum of weights places the budget when no clamp binds), then the
  // largest scale that places at most the budget, to float precision (24 halvings of the bracket).
  double lo = 0, hi = double(budget) / std::max(w_total, 1e-300);
  if (!(hi > 0.0 && hi < 1e30)) hi = 1.0;  // an infinite weight (overflowing variance) makes the sum infinite
  while (place(float(hi), false) <= budget && hi < 1e30) {
    lo = hi;
    hi *= 2;
  }
  for (int it = 0; it < 24; ++it) {
    const double mid = 0.5 * (lo + hi);
    (place(float(mid), false) <= budget ? lo : hi) = mid;
  }
  place(float(lo), true);
}

}  // namespace pt

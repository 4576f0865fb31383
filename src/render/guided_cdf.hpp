#pragma once
// A piecewise-constant distribution's CDF inverted through a guide table (Chen and Asau 1974, "On
// Generating Random Variates from an Empirical Distribution"): guide[g] is the cell holding g / G,
// so a search runs between two neighbouring entries of the table instead of over the whole CDF, and
// the lanes of a batch search together, branch-free. The environment map's rows and columns and the
// mesh light's triangles are drawn through it.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace pt {

/// Lanes find_cells takes at once.
inline constexpr size_t kCdfLanes = 16;

/// Running sums cdf[1, n] of n cells (cdf[0] = 0) divided by their total, or steps of 1 / n where
/// the total is 0 (no cell has weight); cdf[n] = 1 exactly.
void normalize_cdf(float* cdf, int n, double total);
/// guide[g] for g in [0, G] over the CDF cdf[0, n] (n cells); returns the halvings that narrow
/// the widest search range [guide[g], guide[g + 1] + 1) to one entry.
int build_guide(const float* cdf, int n, int G, uint32_t* guide);
/// Index i with cdf[i] <= u < cdf[i + 1] among the cells whose width is positive, and u's place t
/// in it.
int find_cell(const float* cdf, int n, const uint32_t* guide, int G, float u, float& t);
/// find_cell of lanes [0, m), m <= kCdfLanes: lane l searches the CDF at cdf + off[l] with its
/// table at guide + goff[l] (many CDFs of n cells in one array: the environment's columns).
void find_cells(const float* cdf, const uint32_t* guide, const uint32_t* off, const uint32_t* goff, int n, int G, int steps, const float* u,
                size_t m, int* cell, float* t);

/// One distribution over n cells with its guide table (G = n).
class GuidedCdf {
 public:
  GuidedCdf() = default;
  /// From the cumulative sums cdf[0] = 0 <= ... <= cdf[n] = 1 (n + 1 entries, n >= 1).
  explicit GuidedCdf(std::vector<float> cdf);
  int cells() const { return n_; }
  float prob(size_t i) const { return cdf_[i + 1] - cdf_[i]; }
  /// The cell of u, with u's place t in it.
  int find(float u, float& t) const { return find_cell(cdf_.data(), n_, guide_.data(), n_, u, t); }
  /// The cells of u[0, m), kCdfLanes lanes at a time (with t: u's places in them).
  void find(size_t m, const float* u, int* cell, float* t) const;
  void find(size_t m, const float* u, int* cell) const;

 private:
  std::vector<float> cdf_;
  std::vector<uint32_t> guide_;
  int n_ = 0, steps_ = 0;
};

}  // namespace pt

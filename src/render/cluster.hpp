#pragma once
// How a render's work is shared out: the tiles of each pass are handed out on demand, and at the
// pass's end the film is merged by a reduction in which every pixel's values come from the one
// process that rendered its tile (x + 0 = x: the merge is exact, so no split changes a bit). One
// process is the LocalCluster below; the ranks of an MPI job are app/mpi_cluster.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace pt {

class Cluster {
 public:
  virtual ~Cluster() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Collective: a new pass of `tiles` tiles; the hand-out counter starts at 0.
  virtual void begin_pass(size_t tiles) = 0;
  /// The next `want` tile indices of the pass, [first, first + n) clipped to the pass's tiles;
  /// n = 0 when none are left. Called from the rank's main thread only.
  virtual size_t grab(size_t want, size_t& first) = 0;
  /// Collective element-wise sums over the ranks, in place (rank order fixed by the library's
  /// reduction; exact here since at most one rank gives a non-zero value per element).
  virtual void sum(std::vector<double>& v) = 0;
  virtual void sum(std::vector<uint32_t>& v) = 0;
  virtual void sum(std::vector<uint64_t>& v) = 0;
  /// Collective element-wise maximum, in place.
  virtual void max(std::vector<uint8_t>& v) = 0;
  /// Collective: rank 0's values, to every rank.
  virtual void broadcast(std::vector<uint64_t>& v) = 0;
  /// Collective: every rank's value, on rank 0 (index = rank); elsewhere unspecified.
  virtual std::vector<double> gather(double v) = 0;
  /// Collective: every rank's bytes, on rank 0 (index = rank); elsewhere empty.
  virtual std::vector<std::string> gather(const std::string& v) = 0;
  /// Bytes this rank has given to reductions and broadcasts so far.
  virtual uint64_t bytes_exchanged() const { return 0; }
};

/// One process: an atomic counter, and every collective is the identity.
class LocalCluster final : public Cluster {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void begin_pass(size_t tiles) override {
    tiles_ = tiles;
    next_ = 0;
  }
  size_t grab(size_t want, size_t& first) override {
    first = next_.fetch_add(want);
    return first >= tiles_ ? 0 : (first + want > tiles_ ? tiles_ - first : want);
  }
  void sum(std::vector<double>&) override {}
  void sum(std::vector<uint32_t>&) override {}
  void sum(std::vector<uint64_t>&) override {}
  void max(std::vector<uint8_t>&) override {}
  void broadcast(std::vector<uint64_t>&) override {}
  std::vector<double> gather(double v) override { return {v}; }
  std::vector<std::string> gather(const std::string& v) override { return {v}; }

 private:
  size_t tiles_ = 0;
  std::atomic<size_t> next_{0};
};

}  // namespace pt

#pragma once
// Progress: a bar with elapsed time, ETA and rays/s on a terminal, a plain line per 10% otherwise.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <mutex>

namespace pt {

class Progress {
 public:
  Progress(bool enabled, bool terminal);
  /// Thread-safe; called once per finished tile.
  void update(size_t done, size_t total, uint64_t rays);
  void finish();

 private:
  std::atomic<bool> enabled_;  ///< off when told, and once stderr fails (its reader went away)
  bool terminal_;
  std::mutex m_;
  std::chrono::steady_clock::time_point start_, last_;
  int last_decile_ = 0;
  bool drew_ = false;
};

}  // namespace pt

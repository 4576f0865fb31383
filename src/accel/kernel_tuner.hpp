#pragma once
// Online choice between two kernels that give the same answers, by timing their calls.
#include "core/rng.hpp"

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>

namespace pt {

/// Picks, for one kind of query, the faster of two kernels that give every ray the same answer, by
/// timing the calls themselves (online autotuning, as FFTW's planner measures its candidates): each
/// call runs one of the two, by a hash of the call's number (so that neither a thread nor a
/// periodic pattern of calls favours one), until each has traced kTrialRays rays after a warm-up
/// of kWarmupCalls calls; then the one with less time per ray serves kServeRays rays, and a new
/// trial starts (the rays' mix changes during a render). Kernel 0 is the default: kernel 1 is
/// chosen only when it takes under 1 - kMargin of kernel 0's time per ray, so that near ties, where
/// timing noise decides, keep the default. Only the speed depends on the
/// timing: both kernels give the same answers and count the same work, so images and counters do not.
class KernelTuner {
 public:
  static constexpr uint64_t kWarmupCalls = 8, kTrialRays = uint64_t(1) << 15, kServeRays = uint64_t(1) << 23;
  static constexpr double kMargin = 0.02;
  enum class Phase { warmup, trial, serve };
  /// The two kernels: the default, and the other one, chosen only when it is faster by kMargin.
  enum class Candidate : int { base = 0, other = 1 };
  /// The kernel for the next call, and the phase it runs in.
  Candidate pick(Phase& phase) const {
    const int c = choice_.load(std::memory_order_acquire);
    if (c >= 0) {
      phase = Phase::serve;
      return Candidate(c);
    }
    const uint64_t n = calls_.fetch_add(1, std::memory_order_relaxed);
    phase = n < kWarmupCalls ? Phase::warmup : Phase::trial;
    return Candidate(int(mix64(n + 0x9e3779b97f4a7c15ull) & 1u));
  }
  /// What a call of kernel `which` in phase took: rays and nanoseconds.
  void report(Candidate which, Phase phase, uint64_t rays, uint64_t ns) const {
    const int k = int(which);
    if (phase == Phase::warmup) return;
    if (phase == Phase::serve) {
      if (served_.fetch_add(rays, std::memory_order_relaxed) + rays >= kServeRays) retune();
      return;
    }
    ns_[k].fetch_add(ns, std::memory_order_relaxed);
    const uint64_t mine = rays_[k].fetch_add(rays, std::memory_order_relaxed) + rays;
    if (mine < kTrialRays || rays_[1 - k].load(std::memory_order_relaxed) < kTrialRays) return;
    std::lock_guard<std::mutex> lock(m_);
    if (choice_.load(std::memory_order_relaxed) >= 0) return;
    // Time per ray: ns1 / rays1 < (1 - kMargin) ns0 / rays0.
    const double t0 = double(ns_[0].load()) * double(rays_[1].load()), t1 = double(ns_[1].load()) * double(rays_[0].load());
    served_.store(0, std::memory_order_relaxed);
    choice_.store(t1 < (1.0 - kMargin) * t0 ? 1 : 0, std::memory_order_release);
  }
  /// Forgets the choice: the next calls measure again.
  void retune() const {
    std::lock_guard<std::mutex> lock(m_);
    for (int k = 0; k < 2; ++k) {
      ns_[k].store(0, std::memory_order_relaxed);
      rays_[k].store(0, std::memory_order_relaxed);
    }
    calls_.store(0, std::memory_order_relaxed);
    served_.store(0, std::memory_order_relaxed);
    choice_.store(-1, std::memory_order_release);
  }
  /// The kernel chosen; none while measuring.
  std::optional<Candidate> choice() const {
    const int c = choice_.load(std::memory_order_acquire);
    return c < 0 ? std::nullopt : std::optional<Candidate>(Candidate(c));
  }

 private:
  mutable std::mutex m_;
  mutable std::atomic<int> choice_{-1};  ///< a Candidate, or -1 while measuring
  mutable std::atomic<uint64_t> calls_{0}, served_{0};
  mutable std::atomic<uint64_t> ns_[2] = {{0}, {0}}, rays_[2] = {{0}, {0}};
};

}  // namespace pt

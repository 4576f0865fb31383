#pragma once
// Shared by the benchmarks: machine and compiler banner, medians, timers, render settings.
#include "render/settings.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

namespace pt::bench {

inline std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

inline void print_banner(const char* name) {
  std::printf("%s\n", name);
  std::printf("machine : %s, %u hardware threads\n", cpu_model().c_str(), std::thread::hardware_concurrency());
  std::printf("compiler: g++ %s, flags: %s\n", __VERSION__, PT_BENCH_FLAGS);
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

template <class F>
double time_seconds(F&& f) {
  auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Quiet, progress-free render settings on 2 threads (the benchmarks' machine).
inline RenderSettings render_settings(int w, int h, int max_depth, int light_samples) {
  RenderSettings s;
  s.width = w;
  s.height = h;
  s.max_depth = max_depth;
  s.light_samples = light_samples;
  s.threads = 2;
  s.quiet = true;
  s.progress = false;
  return s;
}

}  // namespace pt::bench

#include "render/schedule.hpp"

#include "render/stages.hpp"

#include <algorithm>

namespace pt {

std::vector<Tile> make_tiles(int x0, int y0, int x1, int y1, int size) {
  std::vector<Tile> out;
  for (int y = y0; y < y1; y += size)
    for (int x = x0; x < x1; x += size) out.push_back(Tile{x, y, std::min(x + size, x1), std::min(y + size, y1)});
  return out;
}

SampleSchedule::SampleSchedule(uint32_t spp, bool allocate, bool progressive, double time_budget, double pass_cap)
    : spp_(spp),
      pilot_(std::min(spp, kAllocatePilot)),
      allocate_(allocate),
      progressive_(progressive),
      time_budget_(time_budget),
      pass_cap_(pass_cap) {}

uint32_t SampleSchedule::round_end(uint32_t s) const {
  uint32_t b = pilot_;
  while (b <= s && b < spp_) b = std::min<uint32_t>(spp_, 2 * b);
  return b;
}

size_t SampleSchedule::sweep_passes() const {
  if (!allocate_) return 1;
  size_t n = 1;
  for (uint32_t b = pilot_; b < spp_; b = round_end(b)) ++n;
  return n;
}

bool SampleSchedule::next(double seconds_per_sample, double elapsed, uint32_t& s0, uint32_t& s1) {
  if (end_ >= spp_) return false;
  s0 = end_;
  if (!progressive_) {
    s1 = allocate_ ? round_end(end_) : spp_;
  } else {
    if (end_ > 0 && time_budget_ > 0 && elapsed >= time_budget_) return false;
    s1 = std::min<uint32_t>(spp_, std::max<uint32_t>(1, 2 * end_));
    // Passes do not cross rounds, nor the end of the uniform pilot.
    if (allocate_) s1 = std::min(s1, round_end(end_));
    if (end_ > 0) {
      double cap = pass_cap_;
      if (time_budget_ > 0) cap = std::min(cap, time_budget_ - elapsed);
      const uint32_t most = uint32_t(std::max(1.0, cap / std::max(seconds_per_sample, 1e-9)));
      s1 = std::min(s1, end_ + most);
    }
  }
  end_ = s1;
  return true;
}

}  // namespace pt

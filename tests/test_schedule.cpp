// The sample schedule: which passes a render takes, in each mode, and where the time stops.
#include "render/schedule.hpp"
#include "render/stages.hpp"

#include <doctest/doctest.h>

#include <utility>
#include <vector>

using namespace pt;

namespace {
using Passes = std::vector<std::pair<uint32_t, uint32_t>>;
/// Every pass of a schedule, each timed at seconds_per_sample, the clock advancing by what the
/// passes took.
Passes all_passes(SampleSchedule s, double seconds_per_sample = 0) {
  Passes out;
  uint32_t s0, s1;
  double clock = 0;
  while (s.next(seconds_per_sample, clock, s0, s1)) {
    out.emplace_back(s0, s1);
    clock += seconds_per_sample * double(s1 - s0);
    REQUIRE(out.size() < 10000);
  }
  return out;
}
}  // namespace

TEST_CASE("one sweep: a single pass of every sample") {
  CHECK(all_passes(SampleSchedule(64, false, false, 0)) == Passes{{0, 64}});
  CHECK(all_passes(SampleSchedule(1, false, false, 0)) == Passes{{0, 1}});
  CHECK(SampleSchedule(64, false, false, 0).sweep_passes() == 1);
}

TEST_CASE("--allocate error: rounds of doubling budgets after the pilot, the last at -s") {
  CHECK(kAllocatePilot == 8);
  CHECK(all_passes(SampleSchedule(64, true, false, 0)) == Passes{{0, 8}, {8, 16}, {16, 32}, {32, 64}});
  CHECK(all_passes(SampleSchedule(24, true, false, 0)) == Passes{{0, 8}, {8, 16}, {16, 24}});
  CHECK(all_passes(SampleSchedule(4, true, false, 0)) == Passes{{0, 4}});  // the pilot is at most -s
  CHECK(SampleSchedule(64, true, false, 0).sweep_passes() == 4);
  const SampleSchedule s(100, true, false, 0);
  CHECK(s.round_end(0) == 8);
  CHECK(s.round_end(7) == 8);
  CHECK(s.round_end(8) == 16);
  CHECK(s.round_end(33) == 64);
  CHECK(s.round_end(64) == 100);
}

TEST_CASE("progressive passes double and never cross a round") {
  CHECK(all_passes(SampleSchedule(16, false, true, 0)) == Passes{{0, 1}, {1, 2}, {2, 4}, {4, 8}, {8, 16}});
  CHECK(all_passes(SampleSchedule(20, false, true, 0)) == Passes{{0, 1}, {1, 2}, {2, 4}, {4, 8}, {8, 16}, {16, 20}});
  // --allocate error: the pilot and the rounds end passes too.
  CHECK(all_passes(SampleSchedule(24, true, true, 0)) == Passes{{0, 1}, {1, 2}, {2, 4}, {4, 8}, {8, 16}, {16, 24}});
  CHECK(all_passes(SampleSchedule(12, true, true, 0)) == Passes{{0, 1}, {1, 2}, {2, 4}, {4, 8}, {8, 12}});
}

TEST_CASE("progressive passes last about kMaxPassSeconds at the last pass's rate") {
  // 1/8 s per sample: passes of at most 16 samples after the first.
  const Passes p = all_passes(SampleSchedule(100, false, true, 0), 0.125);
  REQUIRE(!p.empty());
  CHECK(p.front() == std::make_pair(0u, 1u));
  CHECK(p.back().second == 100);
  for (size_t k = 1; k < p.size(); ++k) {
    CHECK(p[k].first == p[k - 1].second);
    CHECK(p[k].second - p[k].first <= uint32_t(kMaxPassSeconds / 0.125));
  }
  // Slower than the cap for one sample: one sample a pass, never none.
  const Passes slow = all_passes(SampleSchedule(5, false, true, 0), 10.0);
  CHECK(slow == Passes{{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}});
}

TEST_CASE("--time: no pass starts once the budget is spent, and the last pass fits what is left") {
  // 1/8 s per sample and 7/8 s of budget (exact in binary): passes of 1, 1, 2 samples (1/2 s),
  // then the 3 that fit in what is left instead of 4; then the budget is spent.
  const Passes p = all_passes(SampleSchedule(1 << 20, false, true, 0.875), 0.125);
  CHECK(p == Passes{{0, 1}, {1, 2}, {2, 4}, {4, 7}});
  // The first pass always runs, whatever the clock says.
  SampleSchedule s(64, false, true, 0.5);
  uint32_t s0, s1;
  CHECK(s.next(0, 100.0, s0, s1));
  CHECK(s0 == 0);
  CHECK(s1 == 1);
  CHECK_FALSE(s.next(1.0, 100.0, s0, s1));
}

TEST_CASE("tiles cover the rectangle once, row by row, at most size pixels a side") {
  const std::vector<Tile> t = make_tiles(3, 2, 40, 20, 16);
  std::vector<int> covered(40 * 20, 0);
  for (const Tile& k : t) {
    CHECK(k.x1 - k.x0 <= 16);
    CHECK(k.y1 - k.y0 <= 16);
    for (int y = k.y0; y < k.y1; ++y)
      for (int x = k.x0; x < k.x1; ++x) ++covered[size_t(y * 40 + x)];
  }
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) CHECK(covered[size_t(y * 40 + x)] == ((x >= 3 && y >= 2) ? 1 : 0));
  CHECK(t.size() == 6);
  CHECK(t[1].x0 == 19);
  CHECK(t[3].y0 == 18);
  CHECK(make_tiles(0, 0, 0, 5, 16).empty());
}

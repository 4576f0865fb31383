#pragma once
// What a render is made of: tiles of pixels (the unit a thread takes) and the passes over sample
// ranges that the schedule hands out (one sweep, --allocate error's rounds, progressive passes
// under --reference / --time).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace pt {

/// A rectangle of pixels, [x0, x1) x [y0, y1).
struct Tile {
  int x0, y0, x1, y1;
};

/// Tiles of at most `size` pixels a side covering [x0, x1) x [y0, y1), row by row.
std::vector<Tile> make_tiles(int x0, int y0, int x1, int y1, int size);

/// Progressive passes last at most about this long: an error row every few seconds, and a --time
/// budget overshot by at most one short pass.
inline constexpr double kMaxPassSeconds = 2.0;

/// The passes of a render: sample ranges [s0, s1) of every pixel, or with --allocate error mean
/// budgets (the image of a pass's end does not depend on how earlier passes were cut).
/// - One sweep: [0, spp).
/// - --allocate error, one sweep: rounds ending at the pilot (kAllocatePilot, at most spp), twice
///   that, ..., spp; each round's samples are placed at its start.
/// - Progressive: passes ending at 1, 2, 4, ... samples per pixel, none crossing a round's end,
///   each cut to take about kMaxPassSeconds (and what is left of --time) at the last pass's rate;
///   no pass starts once --time has run out.
class SampleSchedule {
 public:
  /// pass_cap: the seconds a progressive pass may take (kMaxPassSeconds; a checkpointed render
  /// without --reference passes its checkpoint interval).
  SampleSchedule(uint32_t spp, bool allocate, bool progressive, double time_budget, double pass_cap = kMaxPassSeconds);
  /// Continue after `end` samples (a resumed render).
  void resume_at(uint32_t end) { end_ = end; }
  uint32_t end() const { return end_; }
  /// The next pass [s0, s1); false when the render is done. seconds_per_sample: what one sample
  /// per pixel took in the last pass (ignored before the first); elapsed: seconds since the render
  /// started.
  bool next(double seconds_per_sample, double elapsed, uint32_t& s0, uint32_t& s1);
  /// --allocate error: the end of the round that holds sample `s` (the pilot for s < pilot).
  uint32_t round_end(uint32_t s) const;
  uint32_t pilot() const { return pilot_; }
  uint32_t spp() const { return spp_; }
  /// The passes of a sweep without progressive passes (what next() yields), for progress counts.
  size_t sweep_passes() const;

 private:
  uint32_t spp_, pilot_;
  bool allocate_, progressive_;
  double time_budget_, pass_cap_;
  uint32_t end_ = 0;  ///< samples (mean budget) covered by the passes so far
};

}  // namespace pt

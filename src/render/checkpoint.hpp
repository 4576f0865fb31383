#pragma once
// A render's completed work, as --checkpoint writes it and --resume reads it: the film's sums and
// sample counts, the per-pixel sample ranges and flags, where the sample schedule stands, which
// tiles of the pass in progress are done, the counters of the work done, and the render key (the
// build, the input files' bytes and every setting that changes the image). The bytes end in a
// checksum; a file that is cut short or corrupted is refused by name, and main names every
// difference between its key and the command's.
#include "core/counters.hpp"
#include "render/film.hpp"
#include "render/render_key.hpp"
#include "render/settings.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace pt {

struct RenderState {
  RenderKey key;                    ///< of the render the state belongs to
  uint32_t schedule_end = 0;        ///< samples (mean budget) covered by the passes begun
  bool in_pass = false;             ///< a pass was stopped part-way: pass_s0/s1 and tile_done hold
  uint32_t pass_s0 = 0, pass_s1 = 0;
  std::vector<uint8_t> tile_done;   ///< of the pass in progress
  uint32_t round_begin = 0, round_last = 0;  ///< --allocate error's round in progress
  Film film;
  std::vector<uint32_t> taken, target, round_from, round_to;
  std::vector<uint8_t> done;        ///< -a: pixels that stopped
  TraceCounters counters;           ///< of the work the state holds
  double seconds = 0;               ///< render time the state took, over every run so far

  std::string serialize() const;
  /// Throws InputError naming `name` when the bytes are not a whole, intact checkpoint.
  static RenderState parse(const std::string& bytes, const std::string& name);
};

}  // namespace pt

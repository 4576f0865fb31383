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

/// The state's plain fields (type, name, initial value), declared once: the struct, serialize and
/// parse iterate this list, so a new field is one line.
// clang-format off
#define PT_RENDER_STATE_SCALARS(X)                                                                  \
  X(uint32_t, schedule_end, 0)  /* samples (mean budget) covered by the passes begun */            \
  X(bool, in_pass, false)       /* a pass was stopped part-way: pass_s0/s1 and tile_done hold */    \
  X(uint32_t, pass_s0, 0)                                                                           \
  X(uint32_t, pass_s1, 0)                                                                           \
  X(uint32_t, round_begin, 0)   /* --allocate error's round in progress, [round_begin, round_last) */ \
  X(uint32_t, round_last, 0)                                                                        \
  X(TraceCounters, counters, {}) /* of the work the state holds */                                  \
  X(double, seconds, 0)          /* render time the state took, over every run so far */
// clang-format on
/// Its per-pixel arrays besides the film's (type, name): empty in a mode that keeps none.
// clang-format off
#define PT_RENDER_STATE_PIXEL_ARRAYS(X)                                       \
  X(std::vector<uint32_t>, taken)      /* samples taken (every mode but -a) */ \
  X(std::vector<uint32_t>, target)     /* samples wanted */                    \
  X(std::vector<uint32_t>, round_from) /* --allocate error's round */          \
  X(std::vector<uint32_t>, round_to)                                           \
  X(std::vector<uint8_t>, done)        /* -a: pixels that stopped */
// clang-format on

struct RenderState {
  RenderKey key;  ///< of the render the state belongs to
#define PT_STATE_DECLARE(type, name, init) type name = init;
  PT_RENDER_STATE_SCALARS(PT_STATE_DECLARE)
#undef PT_STATE_DECLARE
  std::vector<uint8_t> tile_done;  ///< of the pass in progress
  Film film;
#define PT_STATE_DECLARE(type, name) type name;
  PT_RENDER_STATE_PIXEL_ARRAYS(PT_STATE_DECLARE)
#undef PT_STATE_DECLARE

  std::string serialize() const;
  /// Throws InputError naming `name` when the bytes are not a whole, intact checkpoint.
  static RenderState parse(const std::string& bytes, const std::string& name);
};

}  // namespace pt

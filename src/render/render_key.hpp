#pragma once
// What decides a render's image, kept in parts that can be compared and named: the build, the
// bytes of every input file, and every setting that changes a pixel, each under the flag a user
// types. A checkpoint stores one, --resume compares it with the command's, and the ranks of an
// MPI job compare theirs before any tile is handed out.
#include "render/settings.hpp"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace pt {

/// (flag as typed, value) for every setting that changes the image, in a fixed order.
using SettingList = std::vector<std::pair<std::string, std::string>>;
SettingList image_settings(const RenderSettings& s);
/// Settings that decide when the render stops, not what a sample is (--time, --target-error,
/// --reference): the ranks of a job must agree on them; a resumed render may change them.
SettingList stopping_settings(const RenderSettings& s);

struct RenderKey {
  std::string build;        ///< build_id() of the program that made it
  std::string scene_file;   ///< as given; named in messages, not compared
  uint64_t scene = 0;       ///< FNV-1a of the scene file's bytes
  std::string map_file;     ///< -e as given, or empty
  uint64_t map = 0;         ///< of the map's bytes (0 without -e)
  std::string camera_file;  ///< -c as given, or empty
  uint64_t camera = 0;      ///< of the camera file's bytes (0 without -c)
  SettingList settings;     ///< image_settings()
  SettingList stopping;     ///< stopping_settings(), compared only when asked

  std::string serialize() const;
  /// Throws InputError naming `name` when the bytes are not a key.
  static RenderKey parse(const std::string& bytes, const std::string& name);
  /// One line per difference, `mine` and `theirs` naming the two sides: "-s: checkpoint 512,
  /// this command 256", "the scene file's bytes differ (...)", "another build (...)". Empty:
  /// the two render the same image.
  std::vector<std::string> differences(const RenderKey& theirs, const std::string& mine, const std::string& their_name,
                                       bool with_stopping = false) const;
  bool operator==(const RenderKey& o) const { return differences(o, "", "").empty(); }
};

/// The key of settings `s` over the bytes of the scene file, the -e map and the -c camera file.
RenderKey make_render_key(const RenderSettings& s, const std::string& scene_bytes, const std::string& map_bytes,
                          const std::string& camera_bytes);

/// make_render_key over the files `s` names (the scene, -e, -c), read whole.
RenderKey read_render_key(const RenderSettings& s);

/// Empty when every rank's key equals rank 0's, stopping settings included; else one message
/// naming each rank that differs and what differs.
std::string rank_disagreement(const std::vector<RenderKey>& keys);

}  // namespace pt

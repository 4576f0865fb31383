#include "render/render_key.hpp"

#include "core/build_info.hpp"
#include "core/error.hpp"
#include "core/file_kind.hpp"
#include "core/hash.hpp"

#include <cstdio>
#include <cstring>

namespace pt {

namespace {

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}
std::string vec(const Vec3& v) { return num(v.x) + " " + num(v.y) + " " + num(v.z); }
const char* on_off(bool b) { return b ? "on" : "off"; }

/// Files are compared by their bytes, so their settings say only whether one is given.
bool is_file_setting(const std::string& flag) { return flag == "-e" || flag == "-c" || flag == "--reference"; }

std::string hex(uint64_t v) {
  char b[20];
  std::snprintf(b, sizeof b, "%016llx", (unsigned long long)v);
  return b;
}

// The key's bytes: lines of "name\tvalue", settings after a "settings" line.
void put_line(std::string& out, const std::string& k, std::string v) {
  for (char& ch : v)
    if (ch == '\t' || ch == '\n') ch = ' ';
  out += k + "\t" + v + "\n";
}

}  // namespace

SettingList image_settings(const RenderSettings& s) {
  const char* modes[] = {"path", "normals", "bvh-cost", "bvh-boxes"};
  const char* falloffs[] = {"file", "inverse-square", "none"};
  std::string rr = s.rr == RouletteMode::Throughput ? "auto" : s.rr == RouletteMode::Off ? "off" : num(s.rr_termination);
  const CameraOverride& c = s.camera;
  return {
      {"-r", std::to_string(s.width) + " " + std::to_string(s.height)},
      {"-s", std::to_string(s.spp)},
      {"-l", std::to_string(s.light_samples)},
      {"-m", std::to_string(s.max_depth)},
      {"-o", s.accumulate_bounces ? "1" : "0"},
      {"--min-depth", std::to_string(s.min_depth)},
      {"--mode", modes[int(s.mode)]},
      {"--bvh-level", s.mode == RenderMode::BvhBoxes ? std::to_string(s.bvh_level) : "none"},
      {"-H", on_off(s.hemisphere)},
      {"--mis", on_off(s.mis)},
      {"--rr", rr},
      {"--rr-depth", std::to_string(s.rr_min_depth)},
      {"--seed", std::to_string(s.seed)},
      {"--sampler", s.sampler == SamplerKind::Sobol ? "sobol" : "random"},
      {"--filter", s.filter == PixelFilter::Box ? "box" : "bh"},
      {"--area-sampling", s.area_product ? "product" : "uniform"},
      {"--ambient-sampling", s.ambient_receiver ? "receiver" : "sky"},
      {"--guide-specular", num(s.guide_specular)},
      {"--point-falloff", falloffs[int(s.point_falloff)]},
      {"--microfacet-sampling", s.microfacet_sampling == MicrofacetSampling::Visible ? "visible" : "normals"},
      {"--env-sampling", env_sampling_name(s.env_sampling)},
      {"--one-sided-emitters", on_off(s.one_sided_emitters)},
      {"--allocate", s.allocate_error ? "error" : "uniform"},
      {"-a", s.adaptive ? std::to_string(s.batch) + " " + num(s.tolerance) : "off"},
      {"-p", s.has_cell ? std::to_string(s.cell_x) + " " + std::to_string(s.cell_y) + " " + std::to_string(s.cell_w) + " " +
                              std::to_string(s.cell_h)
                        : "whole image"},
      {"--file-camera", on_off(c.file_camera)},
      {"--look-from", c.has_look ? vec(c.look_from) : "none"},
      {"--look-at", c.has_look ? vec(c.look_at) : "none"},
      {"--up", vec(c.up)},
      {"--vfov", c.vfov > 0 ? num(c.vfov) : "scene's"},
      {"-b", num(s.lens_radius)},
      {"-d", num(s.focal_distance)},
      {"-e", !s.env_map.empty() ? s.env_map
             : s.environment    ? "a map"
                                : "none"},
      {"-c", c.settings_file.empty() ? "none" : c.settings_file},
  };
}

SettingList stopping_settings(const RenderSettings& s) {
  return {{"--time", s.time_budget > 0 ? num(s.time_budget) : "none"},
          {"--target-error", s.target_error > 0 ? num(s.target_error) : "none"},
          {"--reference", s.reference.empty() ? "none" : s.reference}};
}

RenderKey make_render_key(const RenderSettings& s, const std::string& scene_bytes, const std::string& map_bytes,
                          const std::string& camera_bytes) {
  RenderKey k;
  k.build = build_id();
  k.scene_file = s.scene_file;
  k.scene = fnv1a(scene_bytes);
  k.map_file = s.env_map;
  k.map = s.env_map.empty() ? 0 : fnv1a(map_bytes);
  k.camera_file = s.camera.settings_file;
  k.camera = k.camera_file.empty() ? 0 : fnv1a(camera_bytes);
  k.settings = image_settings(s);
  k.stopping = stopping_settings(s);
  return k;
}

RenderKey read_render_key(const RenderSettings& s) {
  return make_render_key(s, read_file_bytes(s.scene_file), s.env_map.empty() ? "" : read_file_bytes(s.env_map),
                         s.camera.settings_file.empty() ? "" : read_file_bytes(s.camera.settings_file));
}

std::string RenderKey::serialize() const {
  std::string out;
  put_line(out, "build", build);
  put_line(out, "scene_file", scene_file);
  put_line(out, "scene", hex(scene));
  put_line(out, "map_file", map_file);
  put_line(out, "map", hex(map));
  put_line(out, "camera_file", camera_file);
  put_line(out, "camera", hex(camera));
  put_line(out, "settings", std::to_string(settings.size()));
  for (const auto& [flag, value] : settings) put_line(out, flag, value);
  put_line(out, "stopping", std::to_string(stopping.size()));
  for (const auto& [flag, value] : stopping) put_line(out, flag, value);
  return out;
}

RenderKey RenderKey::parse(const std::string& bytes, const std::string& name) {
  std::vector<std::pair<std::string, std::string>> lines;
  size_t at = 0;
  while (at < bytes.size()) {
    const size_t end = bytes.find('\n', at), tab = bytes.find('\t', at);
    if (end == std::string::npos || tab == std::string::npos || tab > end)
      throw InputError(name + ": the render key is malformed (line " + std::to_string(lines.size() + 1) + ")");
    lines.emplace_back(bytes.substr(at, tab - at), bytes.substr(tab + 1, end - tab - 1));
    at = end + 1;
  }
  const char* head[] = {"build", "scene_file", "scene", "map_file", "map", "camera_file", "camera", "settings"};
  if (lines.size() < 8) throw InputError(name + ": the render key is cut short");
  for (size_t i = 0; i < 8; ++i)
    if (lines[i].first != head[i]) throw InputError(name + ": the render key has '" + lines[i].first + "' where '" + head[i] + "' belongs");
  RenderKey k;
  k.build = lines[0].second;
  k.scene_file = lines[1].second;
  k.scene = std::strtoull(lines[2].second.c_str(), nullptr, 16);
  k.map_file = lines[3].second;
  k.map = std::strtoull(lines[4].second.c_str(), nullptr, 16);
  k.camera_file = lines[5].second;
  k.camera = std::strtoull(lines[6].second.c_str(), nullptr, 16);
  const size_t n = size_t(std::strtoull(lines[7].second.c_str(), nullptr, 10));
  if (lines.size() < 9 + n || lines[8 + n].first != "stopping") throw InputError(name + ": the render key's settings are cut short");
  const size_t m = size_t(std::strtoull(lines[8 + n].second.c_str(), nullptr, 10));
  if (lines.size() != 9 + n + m)
    throw InputError(name + ": the render key lists " + std::to_string(lines.size() - 9 - n) + " stopping settings, not " +
                     std::to_string(m));
  k.settings.assign(lines.begin() + 8, lines.begin() + long(8 + n));
  k.stopping.assign(lines.begin() + long(9 + n), lines.end());
  return k;
}

std::vector<std::string> RenderKey::differences(const RenderKey& o, const std::string& mine, const std::string& theirs,
                                                bool with_stopping) const {
  std::vector<std::string> d;
  auto both = [&](const std::string& a, const std::string& b) { return mine + " " + a + ", " + theirs + " " + b; };
  if (build != o.build) d.push_back("another build: " + both("'" + build + "'", "'" + o.build + "'"));
  if (scene != o.scene)
    d.push_back(scene_file == o.scene_file ? "the scene file " + scene_file + " has other bytes"
                                           : "the scene file's bytes differ: " + both(scene_file, o.scene_file));
  if (map != o.map && !map_file.empty() && !o.map_file.empty())
    d.push_back(map_file == o.map_file ? "the environment map " + map_file + " has other bytes"
                                       : "the environment map's bytes differ: " + both(map_file, o.map_file));
  if (camera != o.camera && !camera_file.empty() && !o.camera_file.empty())
    d.push_back(camera_file == o.camera_file ? "the camera file " + camera_file + " has other bytes"
                                             : "the camera file's bytes differ: " + both(camera_file, o.camera_file));
  // Settings by flag, so that a key of an older list still names what it can.
  auto compare = [&](const SettingList& a, const SettingList& b) {
    for (const auto& [flag, value] : a) {
      const std::string* other = nullptr;
      for (const auto& p : b)
        if (p.first == flag) other = &p.second;
      if (!other) {
        d.push_back(flag + ": " + both(value, "(not recorded)"));
        continue;
      }
      const bool differ = is_file_setting(flag) ? ((value == "none") != (*other == "none")) : value != *other;
      if (differ) d.push_back(flag + ": " + both(value, *other));
    }
  };
  compare(settings, o.settings);
  if (with_stopping) compare(stopping, o.stopping);
  return d;
}

std::string rank_disagreement(const std::vector<RenderKey>& keys) {
  std::string msg;
  for (size_t r = 1; r < keys.size(); ++r) {
    const std::vector<std::string> d = keys[0].differences(keys[r], "rank 0", "rank " + std::to_string(r), true);
    if (d.empty()) continue;
    std::string line = "rank " + std::to_string(r) + " differs from rank 0: ";
    for (size_t i = 0; i < d.size(); ++i) line += (i ? "; " : "") + d[i];
    msg += (msg.empty() ? "" : " | ") + line;
  }
  if (msg.empty()) return msg;
  return "the ranks were given different renders, so none is rendered (" + msg + ")";
}

}  // namespace pt

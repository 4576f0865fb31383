#pragma once
// Helpers shared by the test files: paths, temporary folders, running the CLI, small scenes.
#include "scene/scene.hpp"

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace pt::test {

/// How much slower the sanitizer build runs (about 4x a Release render): the heaviest statistical
/// tests divide their sample and ray counts by it there, so the sanitizer run checks the same code
/// paths in its time budget while the Release run keeps the full counts.
#ifdef __SANITIZE_ADDRESS__
inline constexpr int kSanitizerSlowdown = 4;
#else
inline constexpr int kSanitizerSlowdown = 1;
#endif

inline std::string shared_scene(const std::string& rel) { return std::string(PT_SHARED_DIR) + "/scenes/cs184/" + rel; }
inline std::string source_path(const std::string& rel) { return std::string(PT_SOURCE_DIR) + "/" + rel; }
inline std::string shared_path(const std::string& rel) { return std::string(PT_SHARED_DIR) + "/" + rel; }
inline size_t file_size(const std::string& path) {
  std::error_code ec;
  const auto n = std::filesystem::file_size(path, ec);
  return ec ? 0 : size_t(n);
}

inline bool file_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

/// The folders temp_dir made, removed with their contents when the test program exits.
struct TempDirs {
  std::vector<std::string> dirs;
  ~TempDirs() {
    for (const std::string& d : dirs) {
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
    }
  }
};
inline TempDirs& temp_dirs() {
  static TempDirs t;
  return t;
}

/// A fresh folder under /tmp, one per call, gone when the test program exits.
inline std::string temp_dir() {
  char tmpl[] = "/tmp/pt_test_XXXXXX";
  char* d = ::mkdtemp(tmpl);
  if (!d) return std::string("/tmp");
  temp_dirs().dirs.push_back(d);
  return std::string(d);
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

inline std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

/// A PNG's size from its IHDR chunk; false when the file is not a PNG.
inline bool png_size(const std::string& path, int& w, int& h) {
  const std::string b = read_text(path);
  if (b.size() < 24 || b.compare(1, 3, "PNG") != 0) return false;
  auto be32 = [&](size_t i) {
    return int(uint32_t(uint8_t(b[i])) << 24 | uint32_t(uint8_t(b[i + 1])) << 16 | uint32_t(uint8_t(b[i + 2])) << 8 | uint8_t(b[i + 3]));
  };
  w = be32(16);
  h = be32(20);
  return true;
}

/// One argument quoted for the shell (single quotes; a single quote inside as '\'').
inline std::string shell_quote(const std::string& a) {
  std::string q = "'";
  for (char ch : a) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

struct RunResult {
  int exit_code = -1;
  std::string output;  ///< stdout and stderr together
};

/// Run the pathtracer CLI with arguments (shell-quoted by the caller where needed).
inline RunResult run_cli(const std::string& args, const char* bin = PT_PATHTRACER_BIN) {
  RunResult r;
  std::string cmd = std::string(bin) + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Run the CLI with each argument quoted (paths with spaces, quotes, backslashes).
inline RunResult run_cli(const std::vector<std::string>& args, const char* bin = PT_PATHTRACER_BIN) {
  std::string line;
  for (const std::string& a : args) line += (line.empty() ? "" : " ") + shell_quote(a);
  return run_cli(line, bin);
}

/// A small valid COLLADA scene (Y_UP): one quad at z = 0 facing +z, a camera at z = 3, a point
/// light. Parts can be replaced to inject faults.
struct DaeParts {
  std::string positions = "-1 -1 0 1 -1 0 1 1 0 -1 1 0";
  std::string positions_count = "12";
  std::string p = "0 1 2 0 2 3";
  std::string vcount = "3 3";
  std::string count = "2";
  std::string matrix = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1";
  std::string camera_matrix = "1 0 0 0 0 1 0 0 0 0 1 3 0 0 0 1";
  std::string light = "<point><color>1 1 1</color></point>";
  std::string effect_extra;
  bool with_scene = true;
};

inline std::string make_dae(const DaeParts& d = {}) {
  std::string s;
  s += "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  s += "<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n";
  s += "  <asset><up_axis>Y_UP</up_axis></asset>\n";
  s += "  <library_lights><light id=\"L\"><technique_common>" + d.light + "</technique_common></light></library_lights>\n";
  s += "  <library_cameras><camera id=\"C\"><optics><technique_common><perspective><xfov>50</xfov><aspect_ratio>1.333</aspect_ratio>"
       "<znear>0.1</znear><zfar>100</zfar></perspective></technique_common></optics></camera></library_cameras>\n";
  s += "  <library_effects><effect id=\"E\"><profile_COMMON><technique sid=\"common\"><lambert><diffuse><color>0.5 0.5 0.5 1</color>"
       "</diffuse></lambert></technique></profile_COMMON>" +
       d.effect_extra + "</effect></library_effects>\n";
  s += "  <library_materials><material id=\"M\"><instance_effect url=\"#E\"/></material></library_materials>\n";
  s += "  <library_geometries>\n    <geometry id=\"quad-mesh\"><mesh>\n";
  s += "      <source id=\"quad-pos\"><float_array id=\"quad-pos-array\" count=\"" + d.positions_count + "\">" + d.positions +
       "</float_array>\n";
  s += "        <technique_common><accessor source=\"#quad-pos-array\" count=\"4\" stride=\"3\"/></technique_common></source>\n";
  s += "      <vertices id=\"quad-vtx\"><input semantic=\"POSITION\" source=\"#quad-pos\"/></vertices>\n";
  s += "      <polylist material=\"m\" count=\"" + d.count + "\"><input semantic=\"VERTEX\" source=\"#quad-vtx\" offset=\"0\"/>\n";
  s += "        <vcount>" + d.vcount + "</vcount>\n        <p>" + d.p + "</p>\n      </polylist>\n";
  s += "    </mesh></geometry>\n  </library_geometries>\n";
  s += "  <library_visual_scenes><visual_scene id=\"S\">\n";
  s += "    <node id=\"quad\"><matrix>" + d.matrix +
       "</matrix><instance_geometry url=\"#quad-mesh\"><bind_material><technique_common>"
       "<instance_material symbol=\"m\" target=\"#M\"/></technique_common></bind_material></instance_geometry></node>\n";
  s += "    <node id=\"cam\"><matrix>" + d.camera_matrix + "</matrix><instance_camera url=\"#C\"/></node>\n";
  s += "    <node id=\"light\"><matrix>1 0 0 0 0 1 0 0 0 0 1 2 0 0 0 1</matrix><instance_light url=\"#L\"/></node>\n";
  s += "  </visual_scene></library_visual_scenes>\n";
  if (d.with_scene) s += "  <scene><instance_visual_scene url=\"#S\"/></scene>\n";
  s += "</COLLADA>\n";
  return s;
}

}  // namespace pt::test

#pragma once
// Bad-input reporting: a location (file and line or element) plus one message, thrown from the
// loaders and caught once in main, which prints it and exits non-zero (pbrt-v4's FileLoc idea).
#include <stdexcept>
#include <string>

namespace pt {

struct FileLoc {
  std::string file;
  int line = 0;         ///< 1-based; 0 when unknown
  std::string element;  ///< e.g. "geometry 'Cube-mesh'"; empty when unknown
  std::string str() const {
    std::string s = file;
    if (line > 0) s += ":" + std::to_string(line);
    if (!element.empty()) s += " (" + element + ")";
    return s;
  }
};

class InputError : public std::runtime_error {
 public:
  InputError(const FileLoc& loc, const std::string& msg) : std::runtime_error(loc.str() + ": " + msg), loc_(loc) {}
  explicit InputError(const std::string& msg) : std::runtime_error(msg) {}
  const FileLoc& loc() const { return loc_; }

 private:
  FileLoc loc_;
};

/// Throws InputError unless path names an existing regular file (not a folder or device).
void require_regular_file(const std::string& path);

/// Warnings go to stderr with a common prefix; a sink is kept so tests can read them.
void warn(const std::string& msg);
/// Ranks other than 0 of an MPI job keep their warnings to themselves (rank 0 prints them once).
void set_warnings_silent(bool silent);
const std::string& warnings_so_far();
void clear_warnings();

}  // namespace pt

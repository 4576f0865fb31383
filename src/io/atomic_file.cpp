#include "io/atomic_file.hpp"

#include "core/error.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <sys/stat.h>
#include <unistd.h>

namespace pt {

namespace {

std::string temp_name(const std::string& path) { return path + ".tmp" + std::to_string(::getpid()); }

[[noreturn]] void fail(const std::string& path, const char* what, int err) {
  throw InputError(FileLoc{path, 0, ""}, std::string("cannot write ") + what + ": " + std::strerror(err));
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& bytes, const char* what) {
  if (path.empty()) throw InputError(std::string("empty path for the ") + what + " output");
  const std::string tmp = temp_name(path);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail(path, what, errno);
  const bool wrote = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const int write_err = errno;
  const bool closed = std::fclose(f) == 0;
  if (!wrote || !closed) {
    const int err = !wrote ? write_err : errno;
    std::remove(tmp.c_str());
    fail(path, what, err ? err : EIO);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    fail(path, what, err);
  }
}

void check_output_writable(const std::string& path) {
  if (path.empty()) throw InputError("empty output path");
  // The output replaces what is there by a rename: a folder cannot be replaced, and a device or
  // pipe (/dev/null) must not be.
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throw InputError(FileLoc{path, 0, ""}, std::string("cannot write output: ") +
                                               (S_ISDIR(st.st_mode) ? "it is a folder" : "it exists and is not a regular file"));
  const std::string tmp = temp_name(path);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail(path, "output", errno);
  std::fclose(f);
  std::remove(tmp.c_str());
}

}  // namespace pt

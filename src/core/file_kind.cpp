#include "core/file_kind.hpp"

#include "core/error.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace pt {

std::string read_file_bytes(const std::string& path) {
  require_regular_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open file: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(FileLoc{path, 0, ""}, "cannot read file");
  return ss.str();
}

std::string read_head(const std::string& path, size_t n) {
  require_regular_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open file: ") + std::strerror(errno));
  std::string head(n, '\0');
  in.read(&head[0], std::streamsize(n));
  head.resize(size_t(in.gcount()));
  return head;
}

std::string file_kind(const std::string& head) {
  auto starts = [&](const char* magic, size_t len) { return head.size() >= len && std::memcmp(head.data(), magic, len) == 0; };
  if (head.empty()) return "empty";
  if (starts("\x76\x2f\x31\x01", 4)) return "an OpenEXR image";
  if (starts("\x89PNG", 4)) return "a PNG image";
  if (starts("\xFF\xD8\xFF", 3)) return "a JPEG image";
  if (starts("#?", 2)) return "a Radiance HDR image";
  if (starts("PF\n", 3) || starts("Pf\n", 3)) return "a PFM image";
  if (starts("PTCKPT", 6)) return "a pathtracer checkpoint";
  size_t at = 0;
  if (starts("\xEF\xBB\xBF", 3)) at = 3;  // UTF-8 byte order mark
  for (size_t i = at; i < head.size(); ++i)
    if (head[i] == '\0') return "binary data";
  at = head.find_first_not_of(" \t\r\n", at);
  if (at == std::string::npos) return "empty";
  if (head[at] == '<') return "XML";
  // OBJ: its first statement is a comment or one of its keywords.
  for (const char* k : {"v ", "vn ", "vt ", "f ", "o ", "g ", "s ", "mtllib ", "usemtl ", "#"})
    if (head.compare(at, std::strlen(k), k) == 0) return "OBJ text";
  return "text";
}

void require_kind(const std::string& path, const std::string& head, const std::string& want, const std::string& what) {
  const std::string kind = file_kind(head);
  if (kind == want) return;
  if (kind == "empty") throw InputError(FileLoc{path, 0, ""}, "the file is empty; " + what + " was expected");
  throw InputError(FileLoc{path, 0, ""}, "the file holds " + kind + ", not " + what);
}

}  // namespace pt

#pragma once
// What a file holds, read from its first bytes, so that a file of another format than its
// extension says (an OBJ saved as .dae, a PNG named .exr) or an empty one is named as such.
#include <string>

namespace pt {

/// The file's bytes; throws InputError naming it when it cannot be opened or read, or is not a
/// regular file.
std::string read_file_bytes(const std::string& path);

/// The first `n` bytes of the file (fewer when it is shorter); throws InputError when it cannot
/// be opened or is not a regular file.
std::string read_head(const std::string& path, size_t n = 512);

/// "empty", "an OpenEXR image", "a PNG image", "a JPEG image", "a Radiance HDR image", "a PFM
/// image", "XML", "OBJ text", "a pathtracer checkpoint", "binary data" or "text".
std::string file_kind(const std::string& head);

/// Throws InputError naming `path` unless its head is of kind `want` (one of file_kind's words).
/// `what` names what the flag expected ("an environment map (OpenEXR)").
void require_kind(const std::string& path, const std::string& head, const std::string& want, const std::string& what);

}  // namespace pt

#pragma once
// Every output file is written whole or not at all: the bytes go to a temporary file in the target
// folder, which is renamed into place only once it is complete.
#include <string>

namespace pt {

/// Writes bytes to path atomically; throws InputError naming the path and what (e.g. "PNG") when
/// it cannot, leaving neither the temporary nor a partial file behind.
void write_file_atomic(const std::string& path, const std::string& bytes, const char* what);

/// Throws InputError naming the path when a file cannot be created there (checked before a render
/// starts, so that a bad output path costs no render time).
void check_output_writable(const std::string& path);

}  // namespace pt

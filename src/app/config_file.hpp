#pragma once
// --config FILE: the TOML subset the options need (`key = value` a line; a value is a number, a
// bare word, a quoted string, true / false, or an array [a, b]; `#` comments). Anything else,
// a [section] included, is refused with the file and line.
#include <string>
#include <vector>

namespace pt {

struct ConfigEntry {
  int line = 0;                     ///< 1-based
  std::string key;                  ///< as written
  std::vector<std::string> values;  ///< an array's items, or the one value, unquoted
  bool is_bool = false;             ///< the value is true or false
};

/// Throws InputError naming `name` and the line on anything that is not `key = value`.
std::vector<ConfigEntry> parse_config(const std::string& text, const std::string& name);

}  // namespace pt

#include "app/config_file.hpp"

#include "core/error.hpp"

namespace pt {

namespace {

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

/// The line without a `#` comment outside quotes.
std::string strip_comment(const std::string& line) {
  char quote = 0;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '#') {
      return line.substr(0, i);
    }
  }
  return line;
}

/// A scalar: a quoted string loses its quotes; a bare word stays as it is.
std::string scalar(const std::string& v, const FileLoc& at) {
  if (v.empty()) throw InputError(at, "a value is missing");
  if (v[0] == '"' || v[0] == '\'') {
    if (v.size() < 2 || v.back() != v[0]) throw InputError(at, "unterminated string " + v);
    return v.substr(1, v.size() - 2);
  }
  if (v.find_first_of(" \t\"'[]=") != std::string::npos) throw InputError(at, "'" + v + "' is not one value (quote a string)");
  return v;
}

}  // namespace

std::vector<ConfigEntry> parse_config(const std::string& text, const std::string& name) {
  std::vector<ConfigEntry> out;
  int lineno = 0;
  size_t at = 0;
  while (at <= text.size()) {
    const size_t end = std::min(text.find('\n', at), text.size());
    const std::string line = trim(strip_comment(text.substr(at, end - at)));
    at = end + 1;
    ++lineno;
    if (line.empty()) continue;
    const FileLoc loc{name, lineno, ""};
    if (line[0] == '[') throw InputError(loc, "sections are not options: " + line + " (every option is a top-level `key = value`)");
    const size_t eq = line.find('=');
    if (eq == std::string::npos) throw InputError(loc, "expected `key = value`, got '" + line + "'");
    ConfigEntry e;
    e.line = lineno;
    e.key = trim(line.substr(0, eq));
    if (e.key.empty() || e.key.find_first_of(" \t\"'") != std::string::npos) throw InputError(loc, "'" + e.key + "' is not a key");
    const std::string v = trim(line.substr(eq + 1));
    if (!v.empty() && v[0] == '[') {
      if (v.back() != ']') throw InputError(loc, "an array that does not end in ']': " + v);
      const std::string inner = trim(v.substr(1, v.size() - 2));
      size_t p = 0;
      while (!inner.empty() && p <= inner.size()) {
        const size_t comma = std::min(inner.find(',', p), inner.size());
        e.values.push_back(scalar(trim(inner.substr(p, comma - p)), loc));
        p = comma + 1;
      }
      if (e.values.empty()) throw InputError(loc, "an empty array gives '" + e.key + "' no value");
    } else {
      e.values.push_back(scalar(v, loc));
      e.is_bool = v == "true" || v == "false";
    }
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace pt

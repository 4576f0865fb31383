#pragma once
// The course program's log lines ("[PathTracer] ...") on stdout, silenced by --quiet.
#include <cstdarg>
#include <cstdio>

namespace pt {

void set_log_quiet(bool quiet);
bool log_quiet();
void log_line(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace pt

#pragma once
// How incoherent rays (bounce rays, light samples, -H probes) are traced: the one choice that
// --streams, RenderSettings, Accel and trace_rays share (Accel documents each mode).
#include <string>
#include <utility>
#include <vector>

namespace pt {

enum class StreamMode { rule, tuned, off, on };

/// The names a command line gives each mode ("auto" is rule's other name), the first of each its own.
inline const std::vector<std::pair<std::string, StreamMode>>& stream_mode_names() {
  static const std::vector<std::pair<std::string, StreamMode>> names{{"rule", StreamMode::rule},
                                                                     {"auto", StreamMode::rule},
                                                                     {"tuned", StreamMode::tuned},
                                                                     {"on", StreamMode::on},
                                                                     {"off", StreamMode::off}};
  return names;
}

}  // namespace pt

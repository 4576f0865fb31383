// libFuzzer target: the course's camera settings parser (-c).
#include "core/error.hpp"
#include "scene/camera.hpp"

#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    pt::Camera c = pt::parse_camera_settings(std::string(reinterpret_cast<const char*>(data), size), "fuzz.cam", 64, 48);
    (void)c.generate_ray(0.5f, 0.5f);
  } catch (const pt::InputError&) {}
  return 0;
}

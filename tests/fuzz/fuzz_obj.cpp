// libFuzzer target: the OBJ loader (no MTL files are read: the folder is empty).
#include "core/error.hpp"
#include "scene/scene.hpp"

#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    pt::Scene s = pt::load_obj_from_memory(std::string(reinterpret_cast<const char*>(data), size), "fuzz.obj", "/nonexistent");
    (void)s.bounds();
  } catch (const pt::InputError&) {}
  return 0;
}

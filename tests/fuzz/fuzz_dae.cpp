// libFuzzer target: the COLLADA loader. Bad input must end in InputError, nothing else.
#include "core/error.hpp"
#include "scene/scene.hpp"

#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    pt::Scene s = pt::load_dae_from_memory(std::string(reinterpret_cast<const char*>(data), size), "fuzz.dae");
    (void)s.bounds();
  } catch (const pt::InputError&) {}
  return 0;
}

// make_rays MESH.obj OUT_PREFIX [--n N] [--seed S] [--size W H] [--cam FILE.cam]: writes
// OUT_PREFIX_{primary,diffuse,shadow}.bin in the RAYS.md layout (hit fields: +inf / 0xffffffff).
#include "raysets.hpp"

#include <cstdio>
#include <cstdlib>

using namespace pt;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: make_rays MESH.obj OUT_PREFIX [--n N] [--seed S] [--size W H] [--cam FILE.cam]\n");
    return 2;
  }
  size_t n = 2000000;
  uint64_t seed = 42;
  int W = 1024, H = 768;
  std::string cam;
  for (int i = 3; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--n" && i + 1 < argc) n = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--size" && i + 2 < argc) { W = std::atoi(argv[++i]); H = std::atoi(argv[++i]); }
    else if (a == "--cam" && i + 1 < argc) cam = argv[++i];
  }
  try {
    Scene mesh = load_obj(argv[1]);
    PrimaryCamera pc = default_primary_camera(mesh);
    if (!cam.empty()) read_cam_file(cam, pc);
    std::string p = argv[2];
    auto diffuse = make_diffuse(mesh, n, seed);
    bool ok = write_rays(p + "_primary.bin", make_primary(mesh, pc, W, H)) && write_rays(p + "_diffuse.bin", diffuse) &&
              write_rays(p + "_shadow.bin", make_shadow(mesh, diffuse, seed));
    if (!ok) {
      std::fprintf(stderr, "make_rays: cannot write %s_*.bin\n", p.c_str());
      return 1;
    }
    std::printf("wrote %s_{primary,diffuse,shadow}.bin\n", p.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_rays: error: %s\n", e.what());
    return 1;
  }
}

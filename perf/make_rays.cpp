// make_rays MESH.obj OUT_PREFIX [--n N] [--seed S] [--size W H] [--cam FILE.cam] (--help): writes
// OUT_PREFIX_{primary,diffuse,shadow}.bin in the RAYS.md layout (hit fields: +inf / 0xffffffff).
#include "raysets.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>

using namespace pt;

int main(int argc, char** argv) {
  size_t n = 2000000;
  uint64_t seed = 42;
  int W = 1024, H = 768;
  std::vector<int> size;
  std::string cam, mesh_path, prefix;
  CLI::App app("make_rays: the RAYS.md ray sets of a mesh", "make_rays");
  app.add_option("mesh", mesh_path, "the mesh (OBJ)")->required();
  app.add_option("prefix", prefix, "writes PREFIX_primary.bin, PREFIX_diffuse.bin, PREFIX_shadow.bin")->required();
  app.add_option("--n", n, "rays per diffuse and shadow set")->check(CLI::Range(size_t(1), size_t(1) << 32));
  app.add_option("--seed", seed, "the sets' seed");
  app.add_option("--size", size, "primary rays: the image's W H")->expected(2)->check(CLI::Range(1, 1 << 16));
  app.add_option("--cam", cam, "a .cam file for the primary camera")->check(CLI::ExistingFile);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!size.empty()) W = size[0], H = size[1];
  try {
    Scene mesh = load_obj(mesh_path);
    PrimaryCamera pc = default_primary_camera(mesh);
    if (!cam.empty()) read_cam_file(cam, pc);
    const std::string& p = prefix;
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

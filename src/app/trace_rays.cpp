// trace_rays MESH.obj RAYS.bin OUT.bin [--occluded] [-t N] [--streams rule|tuned|on|off] (--help): trace a ray file in the layout of
// RAYS.md through the BVH and write the same layout with this tracer's hit t and primitive id.
#include "accel/bvh.hpp"
#include "accel/accel.hpp"
#include "accel/huge_pages.hpp"
#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "scene/scene.hpp"

#include <CLI/CLI.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <thread>

using namespace pt;

int main(int argc, char** argv) {
  pt::keep_freed_memory();
  try {
    std::vector<std::string> pos(3);
    bool occluded = false;
    Accel::StreamMode streams = Accel::StreamMode::rule;  // the renderer's default
    int threads = int(std::max(1u, std::thread::hardware_concurrency()));
    const std::map<std::string, StreamMode> modes(stream_mode_names().begin(), stream_mode_names().end());
    CLI::App app("trace_rays: a RAYS.md ray file through the renderer's kernel for incoherent rays", "trace_rays");
    app.add_option("mesh", pos[0], "the mesh (OBJ)")->required();
    app.add_option("rays", pos[1], "the ray file (RAYS.md layout)")->required();
    app.add_option("out", pos[2], "the hits, in the same layout")->required();
    app.add_flag("--occluded", occluded, "any-hit queries (shadow rays) instead of closest hits");
    app.add_option("-t", threads, "threads")->check(CLI::Range(1, 4096));
    app.add_option("--streams", streams, "the kernel: by rule (the renderer's default), tuned, streams (on) or one ray at a time (off)")
        ->transform(CLI::CheckedTransformer(modes));
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      return app.exit(e);
    }
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(threads));
    Scene scene = load_obj(pos[0]);
    std::ifstream in(pos[1], std::ios::binary);
    if (!in) throw InputError(FileLoc{pos[1], 0, ""}, "cannot open ray file");
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() % 40 != 0) throw InputError(FileLoc{pos[1], 0, ""}, "size is not a multiple of 40 bytes");
    const size_t n = bytes.size() / 40;
    Bvh bvh = build_bvh(scene);
    Accel accel(scene, bvh);
    accel.set_stream_mode(streams);
    std::vector<Ray> rays(n);
    for (size_t i = 0; i < n; ++i) {
      float f[8];
      std::memcpy(f, &bytes[i * 40], 32);
      rays[i].o = Vec3(f[0], f[1], f[2]);
      rays[i].d = Vec3(f[3], f[4], f[5]);
      rays[i].tmin = f[6];
      rays[i].tmax = f[7];
    }
    std::vector<Hit> hits(n);
    ThreadCounters tc;
    auto t0 = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
      TraceCounters& c = tc.local();
      // The layout's hit fields hold the closest hit; --occluded only times the any-hit query (below).
      accel.closest_many(&rays[r.begin()], r.size(), &hits[r.begin()], c);
    });
    double secs = seconds_since(t0);
    if (occluded) {
      // Time the pure any-hit pass on its own for the rate line (and count its work alone).
      tc.clear();
      auto t1 = std::chrono::steady_clock::now();
      std::vector<uint8_t> occ(n);
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        TraceCounters& c = tc.local();
        accel.occluded_many(&rays[r.begin()], r.size(), &occ[r.begin()], c);
      });
      secs = seconds_since(t1);
      for (size_t i = 0; i < n; ++i)
        if (!occ[i]) hits[i] = Hit{};  // written: the closest hit of the occluded rays
    }
    for (size_t i = 0; i < n; ++i) {
      float t = hits[i].valid() ? hits[i].t : kInf;
      uint32_t id = hits[i].valid() ? hits[i].prim : 0xffffffffu;
      std::memcpy(&bytes[i * 40 + 32], &t, 4);
      std::memcpy(&bytes[i * 40 + 36], &id, 4);
    }
    write_file_atomic(pos[2], std::string(bytes.data(), bytes.size()), "hit file");
    std::printf("rays: %zu  triangles: %zu  threads: %d  kernel: %s\n", n, scene.tris.size(), threads, accel.incoherent_kernel(occluded));
    const TraceCounters tot = merge(tc);
    std::printf("nodes/ray: %.3f  tests/ray: %.3f\n", double(tot.nodes_visited) / double(std::max<size_t>(1, n)),
                double(tot.prim_tests) / double(std::max<size_t>(1, n)));
    std::printf("Mrays/s: %.3f\n", secs > 0 ? double(n) / secs / 1e6 : 0.0);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "trace_rays: error: %s\n", e.what());
    return 1;
  }
}

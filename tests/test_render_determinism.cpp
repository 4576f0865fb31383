// Same command, same image, whatever the thread count; the wavefront and the per-path baseline
// draw the same numbers and produce the same film.
#include "render_util.hpp"
#include "test_util.hpp"
#include "io/exr.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <iterator>

using namespace pt;

namespace {
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

/// Pixels whose radiance sums differ between two renders.
size_t film_differences(const RenderOutput& a, const RenderOutput& b) {
  size_t differ = 0;
  for (size_t i = 0; i < a.film.pixels(); ++i)
    differ += a.film.sum_r[i] != b.film.sum_r[i] || a.film.sum_g[i] != b.film.sum_g[i] || a.film.sum_b[i] != b.film.sum_b[i];
  return differ;
}

/// The small transport settings the kernel-choice tests render with (4 spp, 3 bounces, 2 light samples).
RenderSettings kernel_test_settings() {
  RenderSettings s = test::small_settings(32, 24, 4);
  s.max_depth = 3;
  s.light_samples = 2;
  return s;
}
}  // namespace

TEST_CASE("-t 1 and -t 2 give bit-identical PNG and HDR files") {
  std::string dir = test::temp_dir();
  for (const char* extra : {"-m 4", "-m 4 -a 8 0.05 -s 64", "-H -m 2", "-m 4 --allocate error -s 24"}) {
    CAPTURE(extra);
    std::string common = std::string("--quiet -r 48 36 -s 16 -l 2 ") + extra + " " + test::source_path("scenes/cornell_spheres.dae");
    auto r1 = test::run_cli("-t 1 -f " + dir + "/a.png --hdr " + dir + "/a.pfm " + common);
    auto r2 = test::run_cli("-t 2 -f " + dir + "/b.png --hdr " + dir + "/b.pfm " + common);
    REQUIRE(r1.exit_code == 0);
    REQUIRE(r2.exit_code == 0);
    std::string pa = slurp(dir + "/a.png"), pb = slurp(dir + "/b.png");
    CHECK(pa.size() > 100);
    CHECK(pa == pb);
    CHECK(slurp(dir + "/a.pfm") == slurp(dir + "/b.pfm"));
  }
  CHECK(test::file_exists(dir + "/a_rate.png"));
}

TEST_CASE("wavefront and per-path integrators produce the same film, across scenes and settings") {
  // Both run the shade stage's batches: the wavefront over its queues' chunks, the per-path loop
  // over a batch of one path. The cases cover every BSDF class (diffuse, mirror, glass, refraction,
  // microfacet, emitter), every light kind (area, point, directional, ambient, the environment map,
  // emissive OBJ triangles), -H and the random sampler.
  struct Case {
    const char* file;
    bool file_camera;
    int max_depth, light_samples;
    bool accumulate, mis;
    const char* env = nullptr;
    bool hemisphere = false, random = false;
  };
  const std::string dir = test::temp_dir();
  test::write_text(dir + "/lamp.mtl", "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.2 0.2 0.2\nKe 6 5 4\n");
  test::write_text(
      dir + "/lamp.obj",
      "mtllib lamp.mtl\nv -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nv -0.5 1.5 -0.5\nv 0.5 1.5 -0.5\nv 0.5 1.5 0.5\nv -0.5 1.5 0.5\n"
      "v -2 0 -2\nv 2 0 -2\nv 2 3 -2\nv -2 3 -2\nusemtl white\nf 1 3 2\nf 1 4 3\nf 9 10 11\nf 9 11 12\nusemtl lamp\nf 5 6 7\nf 5 7 8\n");
  const std::string courtyard = test::shared_path("envmaps/courtyard.exr");
  for (const Case& k : {Case{"sky/CBspheres_lambertian.dae", true, 5, 2, true, true}, Case{"sky/CBbunny.dae", false, 5, 1, false, true},
                        Case{"sky/CBspheres_microfacet_al_ag.dae", false, 4, 2, true, true},
                        Case{"sky/CBspheres_lambertian.dae", false, 4, 3, true, false}, Case{"sky/CBgems.dae", false, 4, 1, true, true},
                        Case{"sky/CBspheres.dae", false, 6, 2, true, true}, Case{"sky/CBspheres_refract.dae", false, 5, 1, true, true},
                        Case{"sky/bunny_microfacet_cu_unlit.dae", false, 4, 2, true, true, courtyard.c_str()},
                        Case{"sky/bunny_unlit.dae", false, 3, 1, true, true, courtyard.c_str(), true},
                        Case{"sky/CBspheres.dae", false, 4, 2, true, true, nullptr, false, true},
                        Case{"sky/CBbunny.dae", false, 3, 2, true, true, nullptr, true}, Case{"sky/bunny.dae", false, 4, 2, true, true},
                        Case{"simple/cube.dae", false, 3, 1, true, true}, Case{"meshedit/cow.dae", false, 3, 1, false, true},
                        Case{"lamp.obj", false, 4, 2, true, true}, Case{"lamp.obj", false, 3, 1, true, true, nullptr, true, true}}) {
    CAPTURE(k.file);
    CAPTURE(k.max_depth);
    CAPTURE(k.hemisphere);
    CAPTURE(k.random);
    const std::string file = k.file;
    Scene scene =
        file.size() > 4 && file.substr(file.size() - 4) == ".obj" ? load_obj(dir + "/" + file) : load_dae(test::shared_scene(file));
    RenderSettings s = test::small_settings(24, 18, 8);
    s.camera.file_camera = k.file_camera;
    s.max_depth = k.max_depth;
    s.light_samples = k.light_samples;
    s.accumulate_bounces = k.accumulate;
    s.mis = k.mis;
    s.hemisphere = k.hemisphere;
    if (k.random) s.sampler = SamplerKind::Random;
    if (k.env) s.environment = std::make_shared<EnvironmentMap>(read_radiance_image(k.env), s.env_sampling);
    RenderOutput w = Renderer(scene, s).render();
    RenderSettings p = s;
    p.wavefront = false;
    RenderOutput q = Renderer(scene, p).render();
    CHECK(w.stats.counters.rays() == q.stats.counters.rays());
    size_t differ = 0, lit = 0;
    for (size_t i = 0; i < w.film.pixels(); ++i) {
      differ += w.film.sum_r[i] != q.film.sum_r[i] || w.film.sum_g[i] != q.film.sum_g[i] || w.film.sum_b[i] != q.film.sum_b[i] ||
                w.film.n[i] != q.film.n[i];
      lit += w.film.sum_r[i] > 0.0;
    }
    CHECK(differ == 0);
    CHECK(lit > 0);  // a render of something, not of nothing
  }
  // Samples placed by --allocate error: both integrators take the same samples of each pixel.
  Scene scene = load_dae(test::shared_scene("sky/CBspheres_lambertian.dae"));
  RenderSettings s = test::small_settings(24, 18, 20);
  s.max_depth = 4;
  s.allocate_error = true;
  RenderOutput w = Renderer(scene, s).render();
  RenderSettings p = s;
  p.wavefront = false;
  RenderOutput q = Renderer(scene, p).render();
  CHECK(w.stats.counters.rays() == q.stats.counters.rays());
  size_t differ = 0, uneven = 0;
  for (size_t i = 0; i < w.film.pixels(); ++i) {
    differ += w.film.sum_r[i] != q.film.sum_r[i] || w.film.sum_g[i] != q.film.sum_g[i] || w.film.sum_b[i] != q.film.sum_b[i] ||
              w.film.n[i] != q.film.n[i];
    uneven += w.film.n[i] != 20u;
  }
  CHECK(differ == 0);
  CHECK(uneven > 0);
  // Rendered in progressive passes (--error-log, --time), the same rounds and the same film.
  size_t passes = 0;
  RenderOutput r = Renderer(scene, s).render({}, [&](const PassReport&, const RgbImage&) { return ++passes > 0; });
  CHECK(passes >= 4);  // 1, 2, 4, 8 (the pilot), 16, 20
  CHECK(film_differences(w, r) == 0);
}

TEST_CASE("packets (camera rays, and the light samples of camera hits) leave the film unchanged") {
  for (const char* f : {"sky/CBbunny.dae", "sky/CBspheres_lambertian.dae"}) {
    CAPTURE(f);
    Scene scene = load_dae(test::shared_scene(f));
    RenderSettings s = kernel_test_settings();
    s.packets = false;
    s.shadow_packets = false;
    RenderOutput off = Renderer(scene, s).render();
    for (int mode = 0; mode < 2; ++mode) {
      RenderSettings p = s;
      p.packets = true;
      p.shadow_packets = mode == 1;
      RenderOutput on = Renderer(scene, p).render();
      CHECK(on.stats.counters.rays() == off.stats.counters.rays());
      CHECK(on.stats.counters.camera_rays == off.stats.counters.camera_rays);
      CHECK(film_differences(on, off) == 0);
    }
  }
}

TEST_CASE("ray streams (bounce rays, light samples, hemisphere probes) leave the film unchanged") {
  for (const char* f : {"sky/CBbunny.dae", "sky/CBspheres_lambertian.dae"}) {
    for (bool hemi : {false, true}) {
      CAPTURE(f);
      CAPTURE(hemi);
      Scene scene = load_dae(test::shared_scene(f));
      RenderSettings s = kernel_test_settings();
      s.hemisphere = hemi;
      s.streams = StreamMode::off;
      RenderOutput off = Renderer(scene, s).render();
      s.streams = StreamMode::on;
      RenderOutput on = Renderer(scene, s).render();
      CHECK(on.stats.counters.rays() == off.stats.counters.rays());
      CHECK(on.stats.counters.bounce_rays == off.stats.counters.bounce_rays);
      CHECK(on.stats.counters.shadow_rays == off.stats.counters.shadow_rays);
      CHECK(on.stats.counters.nodes_visited == off.stats.counters.nodes_visited);
      CHECK(film_differences(on, off) == 0);
      CHECK(on.stats.counters.bounce_rays > 0);
    }
  }
}

TEST_CASE("--accel sah, median, mean and none give the same film; none tests every primitive and visits no node") {
  for (const char* f : {"meshedit/cow.dae", "sky/CBspheres_lambertian.dae"}) {
    CAPTURE(f);
    Scene scene = load_dae(test::shared_scene(f));
    RenderSettings s = kernel_test_settings();
    s.width = 16;
    s.height = 12;
    const RenderOutput sah = Renderer(scene, s).render();
    for (AccelChoice a : {AccelChoice::Median, AccelChoice::Mean, AccelChoice::None}) {
      CAPTURE(int(a));
      s.accel = a;
      const RenderOutput o = Renderer(scene, s).render();
      CHECK(film_differences(o, sah) == 0);
      CHECK(o.stats.counters.rays() == sah.stats.counters.rays());
      if (a == AccelChoice::None) {
        CHECK(o.stats.counters.nodes_visited == 0);
        // Every ray tests every triangle (padded to packs of 4) and every sphere, shadow rays up to
        // their first hit.
        CHECK(o.stats.counters.prim_tests > 4 * sah.stats.counters.prim_tests);
      } else {
        CHECK(o.stats.counters.nodes_visited > 0);
      }
    }
  }
}

TEST_CASE("a ray log (bench_render's replay) records every query of a render by kernel, and leaves the film unchanged") {
  Scene scene = load_dae(test::shared_scene("sky/CBbunny.dae"));
  for (int mode = 0; mode < 3; ++mode) {  // camera packets; no packets; camera and shadow packets
    CAPTURE(mode);
    RenderSettings s = kernel_test_settings();
    s.packets = mode != 1;
    s.shadow_packets = mode == 2;
    const RenderOutput plain = Renderer(scene, s).render();
    Renderer r(scene, s);
    RayLog log;
    r.record_rays(&log);
    const RenderOutput logged = r.render();
    CHECK(film_differences(plain, logged) == 0);
    const TraceCounters& c = logged.stats.counters;
    size_t by[4] = {};
    size_t next = 0;  // calls hold consecutive runs of the log's rays
    for (const RayLog::Call& call : log.calls) {
      CHECK(call.first == next);
      by[int(call.query)] += call.count;
      next += call.count;
    }
    CHECK(next == log.rays.size());
    CHECK(log.rays.size() == c.rays());
    CHECK(by[int(RayLog::Query::ClosestPacket)] == (s.packets ? c.camera_rays : 0));
    CHECK(by[int(RayLog::Query::ClosestMany)] == c.bounce_rays + (s.packets ? 0 : c.camera_rays));
    CHECK(by[int(RayLog::Query::OccludedPacket)] + by[int(RayLog::Query::OccludedMany)] == c.shadow_rays);
    CHECK((by[int(RayLog::Query::OccludedPacket)] > 0) == s.shadow_packets);
    // Stopped: the next render records nothing.
    r.record_rays(nullptr);
    const size_t n = log.rays.size();
    r.render();
    CHECK(log.rays.size() == n);
  }
}

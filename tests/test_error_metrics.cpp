// Error metrics on hand-made images, the Monte Carlo rate of relMSE in samples, the reference
// cache key, and the --time / --target-error stops.
#include "render/error_metrics.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <sstream>

using namespace pt;

TEST_CASE("metrics on hand-made images") {
  RgbImage ref(2, 1), x(2, 1);
  ref.px = {Vec3(1.f), Vec3(0.f)};
  x.px = {Vec3(1.5f), Vec3(0.1f)};
  ImageError e = image_error(x, ref);
  // Per channel: d = 0.5 and 0.1; relMSE = (0.25 / 1.01 + 0.01 / 0.01) / 2 per channel.
  CHECK(e.rmse == doctest::Approx(std::sqrt((0.25 + 0.01) / 2)));
  CHECK(e.relmse == doctest::Approx((0.25 / 1.01 + 1.0) / 2));
  CHECK(e.mae == doctest::Approx(0.3));
  ImageError z = image_error(ref, ref);
  CHECK(z.rmse == 0.0);
  CHECK(z.relmse == 0.0);
  CHECK(z.mae == 0.0);
}

TEST_CASE("relMSE falls as 1/samples: log-log slope -1 +- 0.15") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  // The sanitizer build: a quarter of the reference's samples and the three lowest counts (the
  // reference's error stays a sixteenth of the highest count's).
  RenderSettings s = test::small_settings(32, 24, 4096 / test::kSanitizerSlowdown);
  s.camera.file_camera = true;
  s.max_depth = 3;
  s.seed = 12345;  // the reference is independent of the measured renders
  RgbImage ref = Renderer(scene, s).render().image;
  std::vector<double> xs, ys;
  for (int spp : {4, 16, 64, 256}) {
    if (spp * 16 > int(s.spp)) break;
    RenderSettings m = s;
    m.spp = spp;
    m.seed = 1;
    ImageError e = image_error(Renderer(scene, m).render().image, ref);
    xs.push_back(std::log(double(spp)));
    ys.push_back(std::log(e.relmse));
    MESSAGE("-s " << spp << ": relMSE " << e.relmse);
  }
  double mx = 0, my = 0;
  for (size_t i = 0; i < xs.size(); ++i) mx += xs[i] / xs.size(), my += ys[i] / ys.size();
  double sxy = 0, sxx = 0;
  for (size_t i = 0; i < xs.size(); ++i) sxy += (xs[i] - mx) * (ys[i] - my), sxx += (xs[i] - mx) * (xs[i] - mx);
  const double slope = sxy / sxx;
  MESSAGE("log-log slope " << slope);
  CHECK(slope == doctest::Approx(-1.0).epsilon(0.15));
}

TEST_CASE("the reference cache key changes with the scene and with every setting") {
  RenderSettings s;
  const std::string a = reference_cache_key("scene A", s);
  CHECK(a == reference_cache_key("scene A", s));
  CHECK(a != reference_cache_key("scene B", s));
  auto differs = [&](auto mutate) {
    RenderSettings t = s;
    mutate(t);
    return reference_cache_key("scene A", t) != a;
  };
  CHECK(differs([](RenderSettings& t) { t.spp = 2; }));
  CHECK(differs([](RenderSettings& t) { t.width = 801; }));
  CHECK(differs([](RenderSettings& t) { t.max_depth = 7; }));
  CHECK(differs([](RenderSettings& t) { t.light_samples = 3; }));
  CHECK(differs([](RenderSettings& t) { t.hemisphere = true; }));
  CHECK(differs([](RenderSettings& t) { t.rr = RouletteMode::Off; }));
  CHECK(differs([](RenderSettings& t) { t.seed = 9; }));
  CHECK(differs([](RenderSettings& t) { t.camera.file_camera = true; }));
}

TEST_CASE("--time and --target-error stop with a complete image") {
  std::string dir = test::temp_dir();
  const std::string scene = test::source_path("scenes/cornell_spheres.dae");
  auto r = test::run_cli("--quiet -r 40 30 -s 256 -m 3 --file-camera --hdr " + dir + "/ref.pfm -f " + dir + "/ref.png " + scene);
  REQUIRE(r.exit_code == 0);
  auto t = test::run_cli("--no-progress -r 40 30 --time 0.5 -m 3 --file-camera --seed 3 -f " + dir + "/t.png " + scene);
  CAPTURE(t.output);
  CHECK(t.exit_code == 0);
  CHECK(t.output.find("samples per pixel reached") != std::string::npos);
  CHECK(test::file_exists(dir + "/t.png"));
  auto e = test::run_cli("--no-progress -r 40 30 --target-error 0.01 -m 3 --file-camera --seed 3 --reference " + dir +
                         "/ref.pfm --error-log " + dir + "/err.csv -f " + dir + "/e.png " + scene);
  CAPTURE(e.output);
  CHECK(e.exit_code == 0);
  std::ifstream csv(dir + "/err.csv");
  std::string header, line, last;
  std::getline(csv, header);
  CHECK(header == "seconds,spp,rays,rmse,relmse,mae,converged_fraction");
  int rows = 0;
  while (std::getline(csv, line)) last = line, ++rows;
  CHECK(rows >= 2);
  std::vector<std::string> fields;
  std::stringstream ss(last);
  for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
  REQUIRE(fields.size() == 7);
  const double final_relmse = std::stod(fields[4]);
  MESSAGE(rows << " rows, last: " << last);
  CHECK(final_relmse <= 0.01);
  auto bad = test::run_cli("--quiet -r 41 30 --reference " + dir + "/ref.pfm -f " + dir + "/x.png " + scene);
  CHECK(bad.exit_code != 0);
  CHECK(bad.output.find("reference is 40x30") != std::string::npos);
}

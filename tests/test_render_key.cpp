// The render key: what decides the image, compared part by part, each difference named.
#include "core/build_info.hpp"
#include "core/error.hpp"
#include "render/render_key.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {
RenderKey key_of(const RenderSettings& s, const std::string& scene = "scene bytes") { return make_render_key(s, scene, "map", "cam"); }
}  // namespace

TEST_CASE("render key: the bytes round-trip, and equal settings give no difference") {
  RenderSettings s;
  s.scene_file = "a\tb.dae";  // a tab in a path does not break the lines
  const RenderKey k = key_of(s);
  const RenderKey back = RenderKey::parse(k.serialize(), "test");
  CHECK(back.differences(k, "x", "y").empty());
  CHECK(back.build == build_id());
  CHECK(back.settings.size() == k.settings.size());
  CHECK_THROWS_WITH_AS(RenderKey::parse("build\tx\n", "ck.bin"), doctest::Contains("ck.bin: the render key is cut short"), InputError);
}

TEST_CASE("render key: each image setting is named with both values; files compare by bytes") {
  RenderSettings s;
  s.scene_file = "box.dae";
  const RenderKey a = key_of(s);
  auto diff = [&](auto mutate, const std::string& scene = "scene bytes") {
    RenderSettings t = s;
    mutate(t);
    const std::vector<std::string> d = a.differences(key_of(t, scene), "checkpoint", "this command");
    std::string all;
    for (const std::string& x : d) all += x + "|";
    return all;
  };
  CHECK(diff([](RenderSettings& t) { t.spp = 256; }) == "-s: checkpoint 1, this command 256|");
  CHECK(diff([](RenderSettings& t) { t.width = 640, t.height = 480; }) == "-r: checkpoint 800 600, this command 640 480|");
  CHECK(diff([](RenderSettings& t) { t.seed = 3, t.max_depth = 5; }) ==
        "-m: checkpoint 1, this command 5|--seed: checkpoint 0, this command 3|");
  CHECK(diff([](RenderSettings& t) { t.hemisphere = true; }) == "-H: checkpoint off, this command on|");
  CHECK(diff([](RenderSettings& t) { t.mode = RenderMode::Normals; }) == "--mode: checkpoint path, this command normals|");
  // Settings that leave the image as it is are not part of it.
  CHECK(diff([](RenderSettings& t) { t.threads = 7, t.output = "x.png", t.wavefront = false, t.accel = AccelChoice::Median; }).empty());
  CHECK(diff([](RenderSettings&) {}, "other bytes") == "the scene file box.dae has other bytes|");
  CHECK(diff([](RenderSettings& t) { t.scene_file = "b.dae"; }, "other bytes") ==
        "the scene file's bytes differ: checkpoint box.dae, this command b.dae|");
  // A map under another name with the same bytes is the same map; with other bytes it is named.
  RenderSettings m = s;
  m.env_map = "sky.exr";
  RenderSettings m2 = m;
  m2.env_map = "copy/sky.exr";
  CHECK(make_render_key(m, "s", "map", "").differences(make_render_key(m2, "s", "map", ""), "a", "b").empty());
  CHECK(make_render_key(m, "s", "map", "").differences(make_render_key(m2, "s", "other", ""), "a", "b") ==
        std::vector<std::string>{"the environment map's bytes differ: a sky.exr, b copy/sky.exr"});
  CHECK(diff([](RenderSettings& t) { t.env_map = "sky.exr"; }) == "-e: checkpoint none, this command sky.exr|");
  // Another build.
  RenderKey other = a;
  other.build = "abc";
  CHECK(a.differences(other, "checkpoint", "this command") ==
        std::vector<std::string>{"another build: checkpoint '" + std::string(build_id()) + "', this command 'abc'"});
}

TEST_CASE("render key: rank_disagreement names every rank that differs from rank 0") {
  RenderSettings s;
  std::vector<RenderKey> keys{key_of(s), key_of(s), key_of(s)};
  CHECK(rank_disagreement(keys).empty());
  RenderSettings t = s;
  t.spp = 4;
  keys[2] = key_of(t);
  keys[1].build = "old";
  const std::string msg = rank_disagreement(keys);
  CAPTURE(msg);
  CHECK(msg.find("the ranks were given different renders") == 0);
  CHECK(msg.find("rank 1 differs from rank 0: another build") != std::string::npos);
  CHECK(msg.find("rank 2 differs from rank 0: -s: rank 0 1, rank 2 4") != std::string::npos);
  // When to stop: the ranks must agree (their passes end together); a resume may change it.
  RenderSettings timed = s;
  timed.time_budget = 60;
  CHECK(rank_disagreement({key_of(s), key_of(timed)}).find("--time: rank 0 none, rank 1 60") != std::string::npos);
  CHECK(key_of(s).differences(key_of(timed), "checkpoint", "this command").empty());
}

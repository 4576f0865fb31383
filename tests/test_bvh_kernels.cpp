// The BVH's traversal kernels: packets, streams, the kernel tuner and the rules that choose among
// them all give every ray the single-ray answer, with the same counters.
#include "bvh_test_util.hpp"

#include <tbb/task_arena.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <set>

using namespace pt;
using namespace pt::test;

TEST_CASE("packet traversal gives every ray the single-ray answer") {
  auto check = [](const Scene& s, const Bvh& bvh, const std::vector<Ray>& rays) {
    Accel acc(s, bvh);
    TraceCounters single, packet;
    std::vector<Hit> ph(rays.size());
    std::vector<uint8_t> po(rays.size());
    acc.closest_packet(rays.data(), rays.size(), ph.data(), packet);
    acc.occluded_packet(rays.data(), rays.size(), po.data(), packet);
    size_t hit_diff = 0, occ_diff = 0, hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      Hit h = acc.closest(rays[i], single);
      hits += h.valid();
      hit_diff += h.prim != ph[i].prim || h.t != ph[i].t || h.b1 != ph[i].b1 || h.b2 != ph[i].b2;
      occ_diff += acc.occluded(rays[i], single) != bool(po[i]);
    }
    CHECK(hit_diff == 0);
    CHECK(occ_diff == 0);
    CHECK(hits > rays.size() / 10);
    CHECK(packet.rejected_rays == single.rejected_rays);
    return hits;
  };
  // Coherent rays: a pinhole camera's grid (rays of one packet share an octant), with a
  // count that is not a multiple of the packet size, a NaN ray and a shortened ray among them; the
  // centre column and row have zero direction components (their packets go ray by ray).
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  Bvh bb = build_bvh(bunny);
  const Bounds3 box = bunny.bounds();
  const Vec3 eye = box.center() + Vec3(0.f, 0.f, 2.5f * box.extent().z);
  std::vector<Ray> cam;
  for (int y = 0; y < 61; ++y)
    for (int x = 0; x < 67; ++x) {
      Ray r;
      r.o = eye;
      r.d = glm::normalize(Vec3((x - 33) / 60.f, (y - 30) / 60.f, -1.f));
      cam.push_back(r);
    }
  cam[100].d = Vec3(NAN, 0.f, -1.f);
  cam[200].tmax = 0.5f * box.extent().z;
  check(bunny, bb, cam);
  // Incoherent rays (packets with mixed octants go ray by ray), spheres and triangles mixed.
  Scene mixed = soup(3000, 9);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  for (int i = 0; i < 300; ++i) mixed.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.3f, 0);
  mixed.finalize();
  check(mixed, build_bvh(mixed), random_rays(mixed, 20000, 23));
  // Spheres only, coherent: rays from one point toward a 2D grid.
  Scene sp;
  uint32_t m = sp.add_material(Material{});
  for (int i = 0; i < 400; ++i) sp.spheres.add(Vec3(U(rng) * 10.f, U(rng) * 10.f, -20.f + U(rng) * 5.f), 0.5f, m);
  sp.finalize();
  std::vector<Ray> grid;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      Ray r;
      r.o = Vec3(0.f);
      r.d = glm::normalize(Vec3((x - 20) / 40.f, (y - 20) / 40.f, -1.f));
      grid.push_back(r);
    }
  check(sp, build_bvh(sp), grid);
}

TEST_CASE("stream traversal gives every ray the single-ray answer, with the same counters") {
  auto check = [](const Scene& s, std::vector<Ray> rays) {
    const Bvh bvh = build_bvh(s);
    Accel acc(s, bvh);
    rays[rays.size() / 3].d = Vec3(0.f);            // rejected: zero direction
    rays[rays.size() / 2].o = Vec3(NAN, 0.f, 0.f);  // rejected: NaN origin
    TraceCounters single, stream;
    std::vector<Hit> sh(rays.size());
    std::vector<uint8_t> so(rays.size(), 7);
    closest_streams(acc, rays.data(), rays.size(), sh.data(), stream);
    occluded_streams(acc, rays.data(), rays.size(), so.data(), stream);
    size_t hit_diff = 0, occ_diff = 0, hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      const Hit h = acc.closest(rays[i], single);
      hits += h.valid();
      hit_diff += h.prim != sh[i].prim || h.t != sh[i].t || h.b1 != sh[i].b1 || h.b2 != sh[i].b2;
      occ_diff += uint8_t(acc.occluded(rays[i], single)) != so[i];
    }
    CHECK(hit_diff == 0);
    CHECK(occ_diff == 0);
    CHECK(hits > rays.size() / 10);
    CHECK(stream.rejected_rays == single.rejected_rays);
    CHECK(stream.rejected_rays == 4);
    CHECK(stream.nodes_visited == single.nodes_visited);
    CHECK(stream.prim_tests == single.prim_tests);
    // Fewer rays than slots, and none.
    std::vector<Hit> few(3);
    closest_streams(acc, rays.data(), 3, few.data(), stream);
    for (int i = 0; i < 3; ++i) CHECK(few[i].prim == acc.closest(rays[i], single).prim);
    closest_streams(acc, rays.data(), 0, few.data(), stream);
  };
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  check(bunny, random_rays(bunny, 20000, 31));
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  check(building, random_rays(building, 20000, 37));
  Scene mixed = soup(3000, 9);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  for (int i = 0; i < 300; ++i) mixed.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.3f, 0);
  mixed.finalize();
  check(mixed, random_rays(mixed, 20000, 41));
  Scene sp;
  const uint32_t m = sp.add_material(Material{});
  for (int i = 0; i < 400; ++i) sp.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.8f, m);
  sp.finalize();
  check(sp, random_rays(sp, 5000, 43));
  // An empty tree: every ray misses.
  Scene none;
  none.finalize();
  const Bvh eb = build_bvh(none);
  Accel ea(none, eb);
  std::vector<Ray> r(5);
  for (auto& x : r) x.d = Vec3(0.f, 0.f, 1.f);
  std::vector<Hit> h(5);
  std::vector<uint8_t> o(5, 1);
  TraceCounters c;
  closest_streams(ea, r.data(), 5, h.data(), c);
  occluded_streams(ea, r.data(), 5, o.data(), c);
  for (int i = 0; i < 5; ++i) {
    CHECK(!h[i].valid());
    CHECK(o[i] == 0);
  }
}

TEST_CASE("the kernel tuner picks the faster kernel by time per ray and measures again after serving") {
  auto run = [](uint64_t ns0, uint64_t ns1) {
    KernelTuner t;
    constexpr uint64_t kRays = 1000;
    uint64_t calls[2] = {0, 0}, warm = 0;
    int guard = 0;
    while (!t.choice() && ++guard < 100000) {
      KernelTuner::Phase ph;
      const KernelTuner::Candidate k = t.pick(ph);
      warm += ph == KernelTuner::Phase::warmup;
      if (ph == KernelTuner::Phase::trial) ++calls[int(k)];
      t.report(k, ph, kRays, k == KernelTuner::Candidate::base ? ns0 : ns1);
    }
    CHECK(warm == KernelTuner::kWarmupCalls);
    // Both kernels were measured on at least kTrialRays rays, neither far more than the other.
    CHECK(calls[0] * kRays >= KernelTuner::kTrialRays);
    CHECK(calls[1] * kRays >= KernelTuner::kTrialRays);
    CHECK(calls[0] < 3 * calls[1]);
    CHECK(calls[1] < 3 * calls[0]);
    REQUIRE(t.choice());
    const KernelTuner::Candidate chosen = *t.choice();
    // Serving: the choice holds until kServeRays rays, then the tuner measures again.
    uint64_t served = 0;
    while (t.choice() == chosen && served < 2 * KernelTuner::kServeRays) {
      KernelTuner::Phase ph;
      const KernelTuner::Candidate k = t.pick(ph);
      CHECK(ph == KernelTuner::Phase::serve);
      CHECK(k == chosen);
      t.report(k, ph, kRays, 1);
      served += kRays;
    }
    CHECK(served >= KernelTuner::kServeRays);
    CHECK(served < KernelTuner::kServeRays + 2 * kRays);
    CHECK_FALSE(t.choice());
    return int(chosen);
  };
  CHECK(run(300, 100) == 1);  // kernel 1 three times as fast
  CHECK(run(100, 300) == 0);
  CHECK(run(1000, 970) == 1);  // 3% apart: the faster one
  CHECK(run(1000, 990) == 0);  // 1% apart, within KernelTuner::kMargin: the default
}

TEST_CASE("tuned incoherent-ray calls give every ray the single-ray answer, with the same counters") {
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh bvh = build_bvh(building);
  Accel acc(building, bvh);
  REQUIRE(acc.stream_mode() == Accel::StreamMode::rule);  // the default
  acc.set_stream_mode(Accel::StreamMode::tuned);
  CHECK(std::string(acc.incoherent_kernel(false)) == "tuning");
  const std::vector<Ray> rays = random_rays(building, 20000, 53);
  TraceCounters single, tuned;
  std::vector<Hit> sh(rays.size());
  std::vector<uint8_t> so(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    sh[i] = acc.closest(rays[i], single);
    so[i] = acc.occluded(rays[i], single);
  }
  // Enough calls of 256 rays for the tuners to finish their trial: 6 passes over the rays.
  size_t hit_diff = 0, occ_diff = 0;
  constexpr int kPasses = 6;
  for (int pass = 0; pass < kPasses; ++pass) {
    for (size_t i = 0; i < rays.size(); i += 256) {
      const size_t m = std::min<size_t>(256, rays.size() - i);
      Hit h[256];
      uint8_t o[256];
      acc.closest_many(rays.data() + i, m, h, tuned);
      acc.occluded_many(rays.data() + i, m, o, tuned);
      for (size_t j = 0; j < m; ++j) {
        hit_diff += h[j].prim != sh[i + j].prim || h[j].t != sh[i + j].t || h[j].b1 != sh[i + j].b1 || h[j].b2 != sh[i + j].b2;
        occ_diff += o[j] != so[i + j];
      }
    }
  }
  CHECK(hit_diff == 0);
  CHECK(occ_diff == 0);
  CHECK(tuned.nodes_visited == kPasses * single.nodes_visited);
  CHECK(tuned.prim_tests == kPasses * single.prim_tests);
  const std::string ck = acc.incoherent_kernel(false), ak = acc.incoherent_kernel(true);
  MESSAGE("tuned kernels on building's random rays: closest " << ck << ", any " << ak);
  CHECK((ck == "tuned: loop" || ck == "tuned: streams"));
  CHECK((ak == "tuned: loop" || ak == "tuned: streams"));
  acc.retune();
  CHECK(std::string(acc.incoherent_kernel(true)) == "tuning");
  acc.set_stream_mode(StreamMode::on);
  CHECK(std::string(acc.incoherent_kernel(true)) == "streams");
}

TEST_CASE("the default incoherent-ray kernel is a rule of the tree's size and the rays, the same on every run") {
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh small = build_bvh(building);
  REQUIRE(small.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel a(building, small);
  CHECK(a.stream_mode() == Accel::StreamMode::rule);
  CHECK_FALSE(a.rule_streams());
  CHECK(std::string(a.incoherent_kernel(false)) == "rule: loop, streams for incoherent calls of deep walks");
  // Rays that start near one another (a render's queue) go one at a time whatever their walks; rays
  // spread apart take streams exactly when the probe's first kProbeRays walks go deep.
  REQUIRE(small.stats.bytes() > Accel::kProbeTreeBytes);
  const std::vector<Ray> scattered = random_rays(building, 64, 67);
  CHECK(a.origin_spread(scattered.data(), scattered.size()) >= Accel::kIncoherentSpread);
  TraceCounters probe;
  for (size_t i = 0; i < Accel::kProbeRays; ++i) a.closest(scattered[i], probe);
  CHECK(picks_streams(a, scattered.data(), scattered.size()) == (probe.nodes_visited >= Accel::kDeepWalk(false) * Accel::kProbeRays));
  std::vector<Ray> close = scattered;
  for (size_t i = 0; i < close.size(); ++i) close[i].o = scattered[0].o + Vec3(1e-3f * float(i), 0.f, 0.f);
  CHECK(a.origin_spread(close.data(), close.size()) < Accel::kIncoherentSpread);
  CHECK_FALSE(picks_streams(a, close.data(), close.size()));
  // CBbunny's tree (1.6 MiB) is past kProbeTreeBytes: a call spread at least kIncoherentSpread is
  // probed by its first kProbeRays. random_rays starts or aims two thirds of its rays at random
  // triangles, nearly all of them the bunny's: deep walks, streams. Rays from all over the room
  // straight up to the ceiling: short walks, one at a time.
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  const Bvh bb = build_bvh(bunny);
  REQUIRE(bb.stats.bytes() > Accel::kProbeTreeBytes);
  REQUIRE(bb.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel ab(bunny, bb);
  CHECK(std::string(ab.incoherent_kernel(false)) == "rule: loop, streams for incoherent calls of deep walks");
  CHECK(std::string(ab.incoherent_kernel(true)) ==
        "rule: loop, streams for incoherent calls of deep walks, lane order for mostly unoccluded ones");
  auto probe_nodes = [&](const std::vector<Ray>& rs) {
    TraceCounters c;
    for (size_t i = 0; i < Accel::kProbeRays; ++i) ab.closest(rs[i], c);
    return c.nodes_visited;
  };
  const std::vector<Ray> bs = random_rays(bunny, 256, 71);
  CHECK(ab.origin_spread(bs.data(), bs.size()) >= Accel::kIncoherentSpread);
  CHECK(picks_streams(ab, bs.data(), bs.size()) == (probe_nodes(bs) >= Accel::kDeepWalk(false) * Accel::kProbeRays));
  // Deep walks: random rays through a soup of overlapping triangles (a tree past kProbeTreeBytes
  // and under kStreamTreeBytes) take streams.
  {
    const Scene deep = soup(30000, 41);
    const Bvh db = build_bvh(deep);
    REQUIRE(db.stats.bytes() > Accel::kProbeTreeBytes);
    REQUIRE(db.stats.bytes() <= Accel::kStreamTreeBytes);
    const Accel ad(deep, db);
    const std::vector<Ray> ds = random_rays(deep, 256, 73);
    TraceCounters dc;
    for (size_t i = 0; i < Accel::kProbeRays; ++i) ad.closest(ds[i], dc);
    CHECK(ad.origin_spread(ds.data(), ds.size()) >= Accel::kIncoherentSpread);
    CHECK(dc.nodes_visited >= Accel::kDeepWalk(false) * Accel::kProbeRays);
    CHECK(picks_streams(ad, ds.data(), ds.size()));
  }
  std::vector<Ray> up = bs;
  const Bounds3 room = bunny.bounds();
  for (size_t i = 0; i < up.size(); ++i) {
    up[i].o = room.lo + (room.hi - room.lo) * Vec3(i % 2 ? 0.1f : 0.9f, 0.7f, 0.1f + 0.8f * float(i * 7 % 16) / 16.f);
    up[i].d = Vec3(0.f, 1.f, 0.f);
  }
  CHECK(ab.origin_spread(up.data(), up.size()) >= Accel::kIncoherentSpread);
  CHECK(probe_nodes(up) < Accel::kDeepWalk(false) * Accel::kProbeRays);
  CHECK_FALSE(picks_streams(ab, up.data(), up.size()));
  // The probed call (its first rays one at a time, the rest as streams) gives the single-ray
  // answers and counts the same work.
  for (const std::vector<Ray>* rs : {static_cast<const std::vector<Ray>*>(&bs), static_cast<const std::vector<Ray>*>(&up)}) {
    TraceCounters many, one;
    std::vector<Hit> h(rs->size());
    std::vector<uint8_t> o(rs->size());
    ab.closest_many(rs->data(), rs->size(), h.data(), many);
    ab.occluded_many(rs->data(), rs->size(), o.data(), many);
    size_t differ = 0;
    for (size_t i = 0; i < rs->size(); ++i) {
      const Hit single = ab.closest((*rs)[i], one);
      differ += single.prim != h[i].prim || single.t != h[i].t;
    }
    for (size_t i = 0; i < rs->size(); ++i) differ += ab.occluded((*rs)[i], one) != (o[i] != 0);
    CHECK(differ == 0);
    CHECK(many.nodes_visited == one.nodes_visited);
    CHECK(many.prim_tests == one.prim_tests);
  }
  const Scene big = soup(80000, 11);
  const Bvh large = build_bvh(big);
  REQUIRE(large.stats.bytes() > Accel::kStreamTreeBytes);
  Accel b(big, large);
  CHECK(b.rule_streams());
  CHECK(std::string(b.incoherent_kernel(true)) == "rule: streams");
  // The rule's streams give the single-ray answers (the kernels' equality is tested above).
  const std::vector<Ray> rays = random_rays(big, 2000, 59);
  TraceCounters c1, c2;
  std::vector<Hit> h(rays.size());
  b.closest_many(rays.data(), rays.size(), h.data(), c1);
  size_t diff = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Hit one = b.closest(rays[i], c2);
    diff += one.prim != h[i].prim || one.t != h[i].t;
  }
  CHECK(diff == 0);
  CHECK(c1.nodes_visited == c2.nodes_visited);
}

TEST_CASE("any-hit calls whose probe rays mostly pass go on in lane order, with the same answers") {
  // building's tree is past kProbeTreeBytes: an any-hit call of rays spread apart traces its first
  // kAnyProbeRays nearest child first, and the rest in lane order when at most half of those were
  // occluded. The same scattered rays, short (a tenth of the scene: most end in open air) and
  // unbounded (nearly all end at a wall), take the two orders.
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh bvh = build_bvh(building);
  REQUIRE(bvh.stats.bytes() > Accel::kProbeTreeBytes);
  REQUIRE(bvh.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel a(building, bvh);
  const std::vector<Ray> far_rays = random_rays(building, 512, 97);
  std::vector<Ray> short_rays = far_rays;
  const Vec3 e = building.bounds().extent();
  for (Ray& r : short_rays) r.tmax = 0.1f * std::max(e.x, std::max(e.y, e.z));
  auto probe_occluded = [&](const std::vector<Ray>& rs) {
    TraceCounters c;
    size_t occ = 0;
    for (size_t i = 0; i < Accel::kAnyProbeRays; ++i) occ += a.occluded(rs[i], c);
    return occ;
  };
  CHECK(a.origin_spread(far_rays.data(), far_rays.size()) >= Accel::kIncoherentSpread);
  CHECK(2 * probe_occluded(short_rays) <= Accel::kAnyProbeRays);
  CHECK(2 * probe_occluded(far_rays) > Accel::kAnyProbeRays);
  CHECK(picks_lane_order(a, short_rays.data(), short_rays.size()));
  CHECK_FALSE(picks_lane_order(a, far_rays.data(), far_rays.size()));
  CHECK_FALSE(picks_streams(a, short_rays.data(), short_rays.size(), true));
  for (const std::vector<Ray>* rs : {static_cast<const std::vector<Ray>*>(&short_rays), &far_rays}) {
    const bool lanes = picks_lane_order(a, rs->data(), rs->size());
    std::vector<uint8_t> o(rs->size()), again(rs->size());
    TraceCounters many, twice, one, rest;
    a.occluded_many(rs->data(), rs->size(), o.data(), many);
    a.occluded_many(rs->data(), rs->size(), again.data(), twice);
    // The answers are the single-ray query's, and the work is the probe's plus that of the rest
    // in the order the rule chose (the same on every run).
    size_t differ = 0;
    for (size_t i = 0; i < rs->size(); ++i) differ += a.occluded((*rs)[i], one) != (o[i] != 0);
    CHECK(differ == 0);
    CHECK(o == again);
    CHECK(many.nodes_visited == twice.nodes_visited);
    const size_t m = Accel::kAnyProbeRays;
    std::vector<uint8_t> ro(rs->size() - m);
    for (size_t i = 0; i < m; ++i) a.occluded((*rs)[i], rest);
    if (lanes)
      trace_single<true, false, true, false>(bvh, building, rs->data() + m, rs->size() - m, nullptr, ro.data(), rest);
    else
      trace_single<true, false, true>(bvh, building, rs->data() + m, rs->size() - m, nullptr, ro.data(), rest);
    CHECK(many.nodes_visited == rest.nodes_visited);
    CHECK(many.prim_tests == rest.prim_tests);
  }
}

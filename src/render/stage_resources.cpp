#include "render/stage_resources.hpp"

#include <algorithm>
#include <chrono>

namespace pt {

StageResources::StageResources(const Scene& scene, const RenderSettings& settings) : scene_(scene), settings_(settings) {
  const auto t0 = std::chrono::steady_clock::now();
  camera_ = make_camera(scene, settings_.width, settings_.height, settings_.camera);
  // Camera-only emitters (CS184 light quads) get a tree of their own that only camera rays see.
  std::vector<uint8_t> main_mask(scene.tris.size(), 1), cam_mask(scene.tris.size(), 0);
  for (size_t t = 0; t < scene.tris.size(); ++t) {
    if (camera_only(scene, t)) {
      main_mask[t] = 0;
      cam_mask[t] = 1;
      ++camera_only_;
    }
  }
  ctx_.materials.reserve(scene.materials.size());
  for (auto& m : scene.materials) {
    ctx_.materials.push_back(resolve_material(m, settings.microfacet_sampling));
    ctx_.materials.back().emission_two_sided = m.emission_two_sided && !settings.one_sided_emitters;
  }
  ctx_.any_emissive = std::any_of(ctx_.materials.begin(), ctx_.materials.end(), [](const ShadingMaterial& M) { return M.emissive(); });
  lights_ =
      LightSet::build(scene, settings_.light_samples, settings_.point_falloff, settings_.environment.get(), settings_.one_sided_emitters);
  lights_.product_area_sampling = settings_.area_product;
  lights_.ambient_receiver = settings_.ambient_receiver;
  collect_seconds_ = seconds_since(t0);

  const auto t1 = std::chrono::steady_clock::now();
  BuildOptions opt;
  // --accel none still builds a tree (median splits, no spatial splits: each triangle in one
  // pack) for its Tri4 packs, which the brute-force kernel sweeps.
  opt.method = settings_.accel == AccelChoice::Mean  ? SplitMethod::Mean
               : settings_.accel == AccelChoice::Sah ? SplitMethod::Sah
                                                     : SplitMethod::Median;
  bvh_ = build_bvh(scene, opt, camera_only_ ? &main_mask : nullptr);
  if (camera_only_) {
    BuildOptions camera_opt = opt;
    camera_opt.spheres = false;
    camera_bvh_ = build_bvh(scene, camera_opt, &cam_mask);
  }
  build_seconds_ = seconds_since(t1);

  const Accel::Search search = settings_.accel == AccelChoice::None ? Accel::Search::brute_force : Accel::Search::tree;
  accel_ = std::make_unique<Accel>(scene, bvh_, settings_.generic_kernels ? Accel::Kernels::generic : Accel::Kernels::specialized, search);
  accel_->set_stream_mode(settings_.streams);
  if (camera_only_) camera_accel_ = std::make_unique<Accel>(scene, camera_bvh_, Accel::Kernels::specialized, search);
  ctx_.scene = &scene_;
  build_triangle_records();
  ctx_.tree = TreeQueries(accel_.get());
  ctx_.camera_only = camera_accel_.get();
  ctx_.lights = &lights_;
  ctx_.camera = &camera_;
  ctx_.settings = &settings_;
  const size_t light_count = lights_.lights.size() + (lights_.mesh_tris.empty() ? 0 : 1);
  for (size_t u = 0; u < lights_.units.size(); ++u)
    for (int j = 0; j < lights_.units[u].samples; ++j) ctx_.light_pairs.push_back(LightPair{uint32_t(u), j});
  ctx_.probe_count = int(std::max<size_t>(1, light_count)) * std::max(1, settings_.light_samples);
  ctx_.direct_enabled = scene.features.can_light_sample() || settings_.environment != nullptr;
  for (size_t i = 0; i < scene.spheres.size() && ctx_.guide.count < kGuideTargets && settings_.guide_specular > 0.f; ++i) {
    const MaterialKind k = ctx_.materials[scene.spheres.material[i]].kind;
    if (k != MaterialKind::Mirror && k != MaterialKind::Glass && k != MaterialKind::Refraction) continue;
    GuideTargets& g = ctx_.guide;
    g.cx[g.count] = scene.spheres.cx[i], g.cy[g.count] = scene.spheres.cy[i], g.cz[g.count] = scene.spheres.cz[i];
    g.r[g.count] = scene.spheres.r[i];
    ++g.count;
  }
  ctx_.guide.q = ctx_.guide.count > 0 ? settings_.guide_specular : 0.f;
  find_facing_away();
}

void StageResources::build_triangle_records() {
  const TriangleSoA& t = scene_.tris;
  ctx_.tri_index.resize(t.size());
  for (size_t k = 0; k < t.size(); ++k) ctx_.tri_index[k] = TriangleIndex{{t.i0[k], t.i1[k], t.i2[k]}, t.material[k]};
  const uint32_t f = ctx_.vertex_floats();
  ctx_.shading_vertices.resize(t.vertex_count() * f);
  for (size_t v = 0; v < t.vertex_count(); ++v) {
    float* out = ctx_.shading_vertices.data() + v * f;
    out[0] = t.px[v], out[1] = t.py[v], out[2] = t.pz[v];
    if (f == 6) out[3] = t.nx[v], out[4] = t.ny[v], out[5] = t.nz[v];
  }
}

void StageResources::find_facing_away() {
  const Scene& s = scene_;
  const Bounds3 bb = s.bounds();
  if (!bb.valid() || lights_.mesh_tris.empty()) return;
  const float reach = 0.01f * glm::length(bb.extent());
  std::vector<std::vector<uint32_t>> by_material(s.materials.size());
  for (size_t k = 0; k < lights_.mesh_tris.size(); ++k)
    if (!lights_.mesh_two_sided[k]) by_material[s.tris.material[lights_.mesh_tris[k]]].push_back(lights_.mesh_tris[k]);
  TraceCounters counters;
  for (uint32_t m = 0; m < by_material.size(); ++m) {
    const std::vector<uint32_t>& tris = by_material[m];
    if (tris.empty()) continue;
    // 256 cosine-distributed rays from each side, from points spread over the material's triangles.
    constexpr int kRays = 256;
    int useful[2] = {0, 0};
    for (int i = 0; i < kRays; ++i) {
      const uint32_t h = hash32(uint32_t(i) * 0x9e3779b9u + m);
      const uint32_t t = tris[size_t(h) % tris.size()];
      Vec3 a, b, c;
      s.tris.corners(t, a, b, c);
      const Vec3 cr = glm::cross(b - a, c - a);
      const float len = glm::length(cr);
      if (!(len > 0.f)) continue;
      auto u = [&](uint32_t salt) { return float(hash32(h ^ salt) >> 8) * (1.f / 16777216.f); };
      float b1, b2;
      sample_triangle(u(1), u(2), b1, b2);
      const Vec3 p = (1.f - b1 - b2) * a + b1 * b + b2 * c;
      for (int side = 0; side < 2; ++side) {
        const Vec3 n = (side == 0 ? 1.f : -1.f) * cr / len;
        Ray r;
        r.o = offset_ray_origin(p, n, s.offset_scale);
        r.d = to_world(sample_cosine_hemisphere(u(3), u(4)), n);
        const Hit hit = accel_->closest(r, counters);
        useful[side] += hit.valid() && hit.t > reach;
      }
    }
    if (useful[0] < kRays / 10 && useful[1] >= kRays / 2) facing_away_.push_back(m);
  }
}

}  // namespace pt

#include "render/stage_resources.hpp"

#include <algorithm>
#include <chrono>

namespace pt {

namespace {
Accel::StreamMode stream_mode(StreamChoice c) {
  switch (c) {
    case StreamChoice::On: return Accel::StreamMode::on;
    case StreamChoice::Off: return Accel::StreamMode::off;
    case StreamChoice::Tuned: return Accel::StreamMode::tuned;
    case StreamChoice::Rule: break;
  }
  return Accel::StreamMode::rule;
}
}  // namespace

StageResources::StageResources(const Scene& scene, const RenderSettings& settings) : scene_(scene), settings_(settings) {
  const auto t0 = std::chrono::steady_clock::now();
  camera_ = make_camera(scene, settings_.width, settings_.height, settings_.camera);
  // Camera-only emitters (CS184 light quads) get a tree of their own that only camera rays see.
  std::vector<uint8_t> main_mask(scene.tris.size(), 1), cam_mask(scene.tris.size(), 0);
  for (size_t t = 0; t < scene.tris.size(); ++t) {
    const Material& m = scene.materials[scene.tris.material[t]];
    if (m.emissive() && m.emission_camera_only) {
      main_mask[t] = 0;
      cam_mask[t] = 1;
      ++camera_only_;
    }
  }
  ctx_.materials.reserve(scene.materials.size());
  for (auto& m : scene.materials) ctx_.materials.push_back(resolve_material(m, settings.microfacet_sampling));
  lights_ = LightSet::build(scene, settings_.light_samples, settings_.point_falloff, settings_.environment.get());
  lights_.product_area_sampling = settings_.area_product;
  collect_seconds_ = seconds_since(t0);

  const auto t1 = std::chrono::steady_clock::now();
  bvh_ = build_bvh4(scene, BuildOptions{}, camera_only_ ? &main_mask : nullptr);
  if (camera_only_) camera_bvh_ = build_bvh4(scene, BuildOptions{}, &cam_mask, false);
  build_seconds_ = seconds_since(t1);

  accel_ = std::make_unique<Accel>(scene, bvh_, settings_.generic_kernels);
  accel_->set_stream_mode(stream_mode(settings_.streams));
  if (camera_only_) camera_accel_ = std::make_unique<Accel>(scene, camera_bvh_);
  ctx_.scene = &scene_;
  ctx_.accel = accel_.get();
  ctx_.camera_only = camera_accel_.get();
  ctx_.lights = &lights_;
  ctx_.camera = &camera_;
  ctx_.settings = &settings_;
  const size_t light_count = lights_.lights.size() + (lights_.mesh_tris.empty() ? 0 : 1);
  ctx_.probe_count = int(std::max<size_t>(1, light_count)) * std::max(1, settings_.light_samples);
  ctx_.direct_enabled = scene.features.can_light_sample() || settings_.environment != nullptr;
}

}  // namespace pt

#pragma once
// What the stages read, built once per render from the scene and the settings: the camera, the
// trees and their Accels, the light set and the resolved materials. context() is the read-only
// StageContext every stage takes; the Renderer holds one of these, and a stage test builds one
// alone.
#include "accel/accel.hpp"
#include "accel/bvh.hpp"
#include "render/stages.hpp"

#include <memory>

namespace pt {

class StageResources {
 public:
  StageResources(const Scene& scene, const RenderSettings& settings);
  StageResources(const StageResources&) = delete;
  StageResources& operator=(const StageResources&) = delete;

  const StageContext& context() const { return ctx_; }
  /// Records the queries on the scene's tree (not the camera-only one) into log (null: stops
  /// recording); see RayLog.
  void record_rays(RayLog* log) { ctx_.tree.record(log); }
  const RenderSettings& settings() const { return settings_; }
  const Scene& scene() const { return scene_; }
  const Camera& camera() const { return camera_; }
  const Bvh& bvh() const { return bvh_; }
  const Accel& accel() const { return *accel_; }
  const LightSet& lights() const { return lights_; }
  /// Triangles of camera-only emitters (CS184 light quads), in a tree of their own.
  size_t camera_only_triangles() const { return camera_only_; }
  /// Whether triangle t is one of them (left out of the scene's tree).
  static bool camera_only(const Scene& scene, size_t t) {
    const Material& m = scene.materials[scene.tris.material[t]];
    return m.emissive() && m.emission_camera_only;
  }
  double collect_seconds() const { return collect_seconds_; }  ///< materials, lights, camera
  double build_seconds() const { return build_seconds_; }      ///< the trees
  /// Emissive materials with one-sided triangles whose fronts light almost nothing (facing_away):
  /// of rays leaving their fronts, under 10% meet a surface farther than 1% of the scene's
  /// diagonal, while at least half of those leaving their backs do.
  const std::vector<uint32_t>& facing_away_emitters() const { return facing_away_; }

 private:
  const Scene& scene_;
  RenderSettings settings_;
  Camera camera_;
  Bvh bvh_, camera_bvh_;
  std::unique_ptr<Accel> accel_, camera_accel_;
  LightSet lights_;
  StageContext ctx_;
  size_t camera_only_ = 0;
  std::vector<uint32_t> facing_away_;
  void find_facing_away();
  void build_triangle_records();
  double collect_seconds_ = 0, build_seconds_ = 0;
};

}  // namespace pt

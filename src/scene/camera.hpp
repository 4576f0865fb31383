#pragma once
// The pinhole camera of the course program: at the origin looking down -Z, sensor on z = -1
// spanning +-tan(hFov/2) x +-tan(vFov/2), (0,0) bottom-left, then camera-to-world.
#include "core/math.hpp"
#include "scene/scene.hpp"

#include <string>

namespace pt {

struct Camera {
  Vec3 position{0.f};
  glm::mat3 c2w{1.f};       ///< columns: right, up, -view
  float tan_half_h = 0.5f;  ///< tan(hFov/2)
  float tan_half_v = 0.5f;  ///< tan(vFov/2)

  /// Direction through sensor point (sx, sy) in [0,1]^2, (0,0) = bottom-left.
  Ray generate_ray(float sx, float sy) const {
    Vec3 d((2.f * sx - 1.f) * tan_half_h, (2.f * sy - 1.f) * tan_half_v, -1.f);
    d = glm::normalize(d);
    Ray r;
    r.o = position;
    r.d = glm::normalize(c2w * d);
    return r;
  }
  static Camera look_at(const Vec3& eye, const Vec3& target, const Vec3& up, float tan_h, float tan_v);
};

/// How the camera is chosen; the CLI fills this.
struct CameraOverride {
  bool file_camera = false;  ///< --file-camera: the .dae camera as written
  bool has_look = false;     ///< --look-from/--look-at given
  Vec3 look_from{0.f}, look_at{0.f, 0.f, -1.f}, up{0.f, 1.f, 0.f};
  float vfov = 0.f;           ///< --vfov (degrees); 0: keep the scene's
  std::string settings_file;  ///< -c
};

/// CS184 Camera::configure: fit (hfov, vfov) in degrees to the aspect ratio, widening the smaller.
void fit_fov_cs184(double hdeg, double vdeg, double aspect, double& tan_h, double& tan_v);

/// The camera for an image of w x h pixels: the course framing for .dae files, automatic framing
/// for OBJ files, or the overrides.
Camera make_camera(const Scene& scene, int w, int h, const CameraOverride& ov);

/// Parse a course camera settings file (-c); throws InputError naming the file and line.
Camera parse_camera_settings(const std::string& text, const std::string& name, int w, int h);
Camera load_camera_settings(const std::string& path, int w, int h);

}  // namespace pt

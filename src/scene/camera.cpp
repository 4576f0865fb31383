#include "scene/camera.hpp"

#include "core/error.hpp"
#include "core/file_kind.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace pt {

namespace {
constexpr double kPiD = 3.14159265358979323846;
double rad(double deg) { return deg * kPiD / 180.0; }
}  // namespace

Camera Camera::look_at(const Vec3& eye, const Vec3& target, const Vec3& up, float tan_h, float tan_v) {
  Camera c;
  c.position = eye;
  Vec3 f = glm::normalize(target - eye);
  Vec3 u = up;
  if (glm::length(glm::cross(f, glm::normalize(u))) < 1e-6f) u = std::fabs(f.y) < 0.999f ? Vec3(0, 1, 0) : Vec3(0, 0, 1);
  Vec3 r = glm::normalize(glm::cross(f, u));
  Vec3 upv = glm::cross(r, f);
  c.c2w = glm::mat3(r, upv, -f);
  c.tan_half_h = tan_h;
  c.tan_half_v = tan_v;
  return c;
}

void fit_fov_cs184(double hdeg, double vdeg, double aspect, double& tan_h, double& tan_v) {
  double h = hdeg, v = vdeg;
  double ar1 = std::tan(rad(h) / 2) / std::tan(rad(v) / 2);
  if (ar1 < aspect)
    h = 2 * std::atan(std::tan(rad(v) / 2) * aspect) * 180 / kPiD;
  else if (ar1 > aspect)
    v = 2 * std::atan(std::tan(rad(h) / 2) / aspect) * 180 / kPiD;
  tan_h = std::tan(rad(h) / 2);
  tan_v = std::tan(rad(v) / 2);
}

namespace {
Camera frame_scene(const Scene& scene, int w, int h, const CameraOverride& ov);
}  // namespace

Camera make_camera(const Scene& scene, int w, int h, const CameraOverride& ov) {
  const Camera cam = frame_scene(scene, w, h, ov);
  bool finite = all_finite(cam.position) && std::isfinite(cam.tan_half_h) && std::isfinite(cam.tan_half_v);
  for (int k = 0; k < 3; ++k) finite = finite && all_finite(cam.c2w[k]);
  if (!finite) {
    const Bounds3 b = scene.bounds();
    char what[160];
    std::snprintf(what, sizeof what, "the scene fits single precision but its framing does not: the bounding box spans %g x %g x %g",
                  double(b.hi.x) - b.lo.x, double(b.hi.y) - b.lo.y, double(b.hi.z) - b.lo.z);
    throw InputError(FileLoc{scene.source, 0, ""},
                     std::string(what) + " and the camera's position or frame overflows; scale the scene down");
  }
  return cam;
}

namespace {
Camera frame_scene(const Scene& scene, int w, int h, const CameraOverride& ov) {
  if (!ov.settings_file.empty()) return load_camera_settings(ov.settings_file, w, h);
  const double aspect = double(w) / double(h);
  Bounds3 b = scene.bounds();
  Vec3 center = b.valid() ? b.center() : Vec3(0.f);
  float diag = b.valid() ? glm::length(b.extent()) : 1.f;
  if (!(diag > 0.f)) diag = 1.f;

  if (ov.has_look) {
    double vdeg = ov.vfov > 0 ? ov.vfov : (scene.camera.present ? scene.camera.vfov : 30.0);
    double tv = std::tan(rad(vdeg) / 2);
    return Camera::look_at(ov.look_from, ov.look_at, ov.up, float(tv * aspect), float(tv));
  }
  if (scene.camera.present) {
    const CameraDesc& cd = scene.camera;
    if (ov.file_camera) {
      double th, tv;
      fit_fov_cs184(cd.hfov, cd.vfov, aspect, th, tv);
      if (ov.vfov > 0) {
        tv = std::tan(rad(ov.vfov) / 2);
        th = tv * aspect;
      }
      return Camera::look_at(cd.position, cd.position + cd.view_dir, cd.up, float(th), float(tv));
    }
    // The course program: keep the view direction, back off 1.5 diagonals from the box centre,
    // world +Y up; the focal length in pixels is fixed by an 800x600 frame.
    double th800, tv800;
    fit_fov_cs184(cd.hfov, cd.vfov, 800.0 / 600.0, th800, tv800);
    double focal_px = 400.0 / th800;
    double th = (w / 2.0) / focal_px, tv = (h / 2.0) / focal_px;
    if (ov.vfov > 0) {
      tv = std::tan(rad(ov.vfov) / 2);
      th = tv * aspect;
    }
    Vec3 eye = center - cd.view_dir * (1.5f * diag);
    return Camera::look_at(eye, center, Vec3(0, 1, 0), float(th), float(tv));
  }
  // No camera in the file (OBJ): RAYS.md's default framing, eye on +Z 2.5 diagonals away, 30 deg.
  double vdeg = ov.vfov > 0 ? ov.vfov : 30.0;
  double tv = std::tan(rad(vdeg) / 2);
  Vec3 eye = center + Vec3(0.f, 0.f, 2.5f * diag);
  return Camera::look_at(eye, center, Vec3(0, 1, 0), float(tv * aspect), float(tv));
}
}  // namespace

Camera parse_camera_settings(const std::string& text, const std::string& name, int w, int h) {
  // Six lines (course Camera::dump_settings): hFov vFov ar nClip fClip / pos(3) target(3) /
  // phi theta r minR maxR / c2w (9, row-major) / screenW screenH screenDist / focalDist lensRadius.
  static const int kCounts[6] = {5, 6, 5, 9, 3, 2};
  std::vector<std::vector<double>> rows;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (rows.size() < 6 && std::getline(in, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::vector<double> vals;
    const char* s = line.c_str();
    while (*s) {
      while (*s == ' ' || *s == '\t' || *s == '\r') ++s;
      if (!*s) break;
      char* e = nullptr;
      double v = std::strtod(s, &e);
      if (e == s) throw InputError(FileLoc{name, lineno, ""}, "expected a number");
      if (!std::isfinite(v)) throw InputError(FileLoc{name, lineno, ""}, "NaN or Inf in camera settings");
      vals.push_back(v);
      s = e;
    }
    size_t want = size_t(kCounts[rows.size()]);
    if (vals.size() != want)
      throw InputError(FileLoc{name, lineno, ""}, "expected " + std::to_string(want) + " numbers, found " + std::to_string(vals.size()));
    rows.push_back(vals);
  }
  if (rows.size() < 6) throw InputError(FileLoc{name, lineno, ""}, "camera settings need 6 lines, found " + std::to_string(rows.size()));
  double hf = rows[0][0], vf = rows[0][1];
  if (!(hf > 0 && hf < 180 && vf > 0 && vf < 180)) throw InputError(FileLoc{name, 1, ""}, "field of view must be in (0, 180) degrees");
  Camera c;
  c.position = Vec3(float(rows[1][0]), float(rows[1][1]), float(rows[1][2]));
  glm::mat3 m;
  for (int i = 0; i < 9; ++i) m[i % 3][i / 3] = float(rows[3][i]);
  for (int col = 0; col < 3; ++col) {
    float len = glm::length(m[col]);
    if (!(len > 1e-6f)) throw InputError(FileLoc{name, 4, ""}, "camera-to-world matrix is singular");
    m[col] /= len;
  }
  // A rotation: orthogonal columns, determinant +1. The course writes 6-8 significant digits, so
  // 1e-3 leaves room for rounding; anything else would frame a sheared or mirrored view.
  const float d01 = glm::dot(m[0], m[1]), d02 = glm::dot(m[0], m[2]), d12 = glm::dot(m[1], m[2]);
  const float det = glm::determinant(m);
  if (std::fabs(d01) > 1e-3f || std::fabs(d02) > 1e-3f || std::fabs(d12) > 1e-3f || std::fabs(det - 1.f) > 1e-3f) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "the camera-to-world matrix is not a rotation (its columns' dot products are %.3g, %.3g, %.3g and its "
                  "determinant %.4g; a rotation has 0, 0, 0 and 1)",
                  double(d01), double(d02), double(d12), double(det));
    throw InputError(FileLoc{name, 4, ""}, b);
  }
  c.c2w = m;
  double th, tv;
  fit_fov_cs184(hf, vf, double(w) / double(h), th, tv);
  c.tan_half_h = float(th);
  c.tan_half_v = float(tv);
  return c;
}

Camera load_camera_settings(const std::string& path, int w, int h) {
  require_kind(path, read_head(path), "text", "camera settings (six lines of numbers)");
  std::ifstream in(path);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open camera settings: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_camera_settings(ss.str(), path, w, h);
}

}  // namespace pt

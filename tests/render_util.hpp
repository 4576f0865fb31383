#pragma once
// Small programmatic scenes for the integrator tests: spheres of triangles facing inward.
#include "render/integrator.hpp"

#include <cmath>

namespace pt::test {

/// Closed tessellated sphere; winding makes the front face point inward (toward the centre).
inline void add_inward_sphere(Scene& s, const Vec3& c, float R, int nt, int np, uint32_t material) {
  const uint32_t base = uint32_t(s.tris.vertex_count());
  s.tris.add_vertex(c + Vec3(0, R, 0));
  for (int i = 1; i < nt; ++i)
    for (int j = 0; j < np; ++j) {
      float th = kPi * float(i) / float(nt), ph = 2 * kPi * float(j) / float(np);
      s.tris.add_vertex(c + R * Vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
    }
  s.tris.add_vertex(c + Vec3(0, -R, 0));
  const uint32_t south = uint32_t(s.tris.vertex_count() - 1);
  auto ring = [&](int i, int j) { return base + 1 + uint32_t((i - 1) * np + (j % np)); };
  for (int j = 0; j < np; ++j) s.tris.add_triangle(base, ring(1, j), ring(1, j + 1), material);
  for (int i = 1; i + 1 < nt; ++i)
    for (int j = 0; j < np; ++j) {
      s.tris.add_triangle(ring(i, j), ring(i + 1, j), ring(i, j + 1), material);
      s.tris.add_triangle(ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1), material);
    }
  for (int j = 0; j < np; ++j) s.tris.add_triangle(south, ring(nt - 1, j + 1), ring(nt - 1, j), material);
}

/// The emitting furnace: a closed inward sphere of radius 1 at the origin, diffuse with the given
/// albedo and emitting radiance 1; every pixel converges to 1 / (1 - albedo).
inline Scene emitting_furnace(float albedo, int nt, int np, const char* name) {
  Scene s;
  s.source = name;
  Material m;
  m.albedo = Vec3(albedo);
  m.emission = Vec3(1.f);
  add_inward_sphere(s, Vec3(0.f), 1.f, nt, np, s.add_material(m));
  s.finalize();
  return s;
}

/// Mean and standard error of the image's luminance (pixels are independent estimates).
struct ImageMean {
  double mean = 0, stderr_ = 0;
};
inline ImageMean image_mean(const RgbImage& img) {
  double s = 0, s2 = 0;
  const double n = double(img.px.size());
  for (auto& p : img.px) {
    double y = luminance(p);
    s += y;
    s2 += y * y;
  }
  ImageMean m;
  m.mean = s / n;
  m.stderr_ = std::sqrt(std::max(0.0, (s2 / n - m.mean * m.mean) / (n - 1)));
  return m;
}

/// Image mean, its standard error and the worst pixel against an expected value, from the film's
/// illuminance moments (pixels are independent; the per-pixel variances are pooled).
struct PixelStats {
  double mean = 0, se = 0;  ///< image mean and its standard error
  double worst_z = 0;       ///< largest |pixel - expected| / pooled pixel standard error
};

inline PixelStats stats_against(const RenderOutput& out, double expected) {
  PixelStats st;
  const Film& f = out.film;
  double sum = 0, var = 0;
  size_t np = 0;
  for (size_t p = 0; p < f.pixels(); ++p) {
    uint32_t n = f.n[p];
    if (n < 2) continue;
    double mu = f.sum_y[p] / n;
    sum += mu;
    var += std::max(0.0, (f.sum_y2[p] - n * mu * mu) / (n - 1)) / n;
    ++np;
  }
  st.mean = sum / double(np);
  st.se = std::sqrt(var) / double(np);
  // Every pixel of a furnace estimates the same value: pool the per-pixel variances.
  const double pixel_se = std::sqrt(var / double(np));
  for (size_t p = 0; p < f.pixels(); ++p)
    if (f.n[p] >= 2) st.worst_z = std::max(st.worst_z, std::fabs(f.sum_y[p] / f.n[p] - expected) / pixel_se);
  return st;
}

inline RenderSettings small_settings(int w, int h, int spp) {
  RenderSettings s;
  s.width = w;
  s.height = h;
  s.spp = spp;
  s.quiet = true;
  s.progress = false;
  s.pixel_variance = true;
  return s;
}

/// small_settings with a 90-degree camera at the origin looking toward look_at (inside a furnace).
inline RenderSettings inside_camera(int w, int h, int spp, int depth, const Vec3& look_at) {
  RenderSettings s = small_settings(w, h, spp);
  s.max_depth = depth;
  s.camera.has_look = true;
  s.camera.look_from = Vec3(0.f);
  s.camera.look_at = look_at;
  s.camera.vfov = 90.f;
  return s;
}

}  // namespace pt::test

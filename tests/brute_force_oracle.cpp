#include "brute_force_oracle.hpp"

#include <algorithm>

namespace pt {

namespace {
/// Every sphere against the ray, keeping the closest (shared by both oracles).
void closest_sphere(const Scene& s, Ray& ray, Hit& best) {
  for (size_t i = 0; i < s.spheres.size(); ++i) {
    float t;
    const uint32_t id = PrimId::sphere(uint32_t(i)).bits;
    if (intersect_sphere(ray, s.spheres.center(i), s.spheres.r[i], t) && closer(t, id, best)) {
      best = Hit{t, id, 0.f, 0.f};
      ray.tmax = t;
    }
  }
}
bool any_sphere(const Scene& s, const Ray& r) {
  for (size_t i = 0; i < s.spheres.size(); ++i) {
    float t;
    if (intersect_sphere(r, s.spheres.center(i), s.spheres.r[i], t)) return true;
  }
  return false;
}
}  // namespace

Hit brute_force_closest(const Scene& s, const Ray& r) {
  Hit best;
  if (!ray_is_valid(r)) return best;
  Ray ray = r;
  const WatertightRay w(r.d);
  for (size_t i = 0; i < s.tris.size(); ++i) {
    Vec3 a, b, c;
    s.tris.corners(i, a, b, c);
    float t, b1, b2;
    if (intersect_triangle(ray, w, a, b, c, t, b1, b2) && closer(t, uint32_t(i), best)) {
      best = Hit{t, uint32_t(i), b1, b2};
      ray.tmax = t;
    }
  }
  closest_sphere(s, ray, best);
  return best;
}

bool brute_force_any(const Scene& s, const Ray& r) {
  if (!ray_is_valid(r)) return false;
  const WatertightRay w(r.d);
  for (size_t i = 0; i < s.tris.size(); ++i) {
    Vec3 a, b, c;
    s.tris.corners(i, a, b, c);
    float t, b1, b2;
    if (intersect_triangle(r, w, a, b, c, t, b1, b2)) return true;
  }
  return any_sphere(s, r);
}

BruteForceOracle::BruteForceOracle(const Scene& s) : scene_(s) {
  const size_t n = s.tris.size();
  v_.resize(3 * n);
  cx_.resize(n);
  cy_.resize(n);
  cz_.resize(n);
  rad_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    s.tris.corners(i, v_[3 * i], v_[3 * i + 1], v_[3 * i + 2]);
    glm::dvec3 a(v_[3 * i]), b(v_[3 * i + 1]), c(v_[3 * i + 2]);
    glm::dvec3 m = (a + b + c) / 3.0;
    double r = std::sqrt(std::max({glm::dot(a - m, a - m), glm::dot(b - m, b - m), glm::dot(c - m, c - m)}));
    cx_[i] = m.x;
    cy_[i] = m.y;
    cz_[i] = m.z;
    rad_[i] = r * (1 + 1e-6) + 1e-30 + 1e-7 * glm::length(m);  // generous: rounding of the float test
  }
}

bool BruteForceOracle::may_hit(size_t i, const Ray& r, double inv_len2) const {
  const double fx = cx_[i] - double(r.o.x), fy = cy_[i] - double(r.o.y), fz = cz_[i] - double(r.o.z);
  const double dx = r.d.x, dy = r.d.y, dz = r.d.z;
  const double tp = (fx * dx + fy * dy + fz * dz) * inv_len2;  // parameter of the closest approach
  const double px = fx - tp * dx, py = fy - tp * dy, pz = fz - tp * dz;
  const double rr = rad_[i];
  if (px * px + py * py + pz * pz > rr * rr) return false;
  const double dt = rr * std::sqrt(inv_len2);
  return tp + dt * 1.000001 >= double(r.tmin) && tp - dt * 1.000001 <= double(r.tmax);
}

Hit BruteForceOracle::closest(const Ray& r) const {
  Hit best;
  if (!ray_is_valid(r)) return best;
  Ray ray = r;
  const WatertightRay w(r.d);
  const double inv_len2 = 1.0 / glm::dot(glm::dvec3(r.d), glm::dvec3(r.d));
  for (size_t i = 0; i < rad_.size(); ++i) {
    if (!may_hit(i, ray, inv_len2)) continue;
    float t, b1, b2;
    if (intersect_triangle(ray, w, v_[3 * i], v_[3 * i + 1], v_[3 * i + 2], t, b1, b2) && closer(t, uint32_t(i), best)) {
      best = Hit{t, uint32_t(i), b1, b2};
      ray.tmax = t;
    }
  }
  closest_sphere(scene_, ray, best);
  return best;
}

bool BruteForceOracle::any(const Ray& r) const {
  if (!ray_is_valid(r)) return false;
  const WatertightRay w(r.d);
  const double inv_len2 = 1.0 / glm::dot(glm::dvec3(r.d), glm::dvec3(r.d));
  for (size_t i = 0; i < rad_.size(); ++i) {
    if (!may_hit(i, r, inv_len2)) continue;
    float t, b1, b2;
    if (intersect_triangle(r, w, v_[3 * i], v_[3 * i + 1], v_[3 * i + 2], t, b1, b2)) return true;
  }
  return any_sphere(scene_, r);
}

}  // namespace pt

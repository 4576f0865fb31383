#pragma once
// The tests' oracle for ray queries: every primitive against the ray, no acceleration structure
// (the renderer's own --accel none is accel/brute.hpp, over the tree's packs).
#include "accel/intersect.hpp"
#include "scene/scene.hpp"

#include <vector>

namespace pt {

/// The brute-force oracle: every primitive, no acceleration structure.
Hit brute_force_closest(const Scene& s, const Ray& r);
bool brute_force_any(const Scene& s, const Ray& r);

/// The same oracle over a flat copy of the triangles, with an exact-safe bounding-sphere reject in
/// double before each watertight test (for tests that trace 1e5 rays against 5e4 triangles).
/// Answers are identical to brute_force_closest / brute_force_any.
class BruteForceOracle {
 public:
  explicit BruteForceOracle(const Scene& s);
  Hit closest(const Ray& r) const;
  bool any(const Ray& r) const;

 private:
  bool may_hit(size_t i, const Ray& r, double inv_len2) const;
  const Scene& scene_;
  std::vector<Vec3> v_;  ///< 3 corners per triangle
  std::vector<double> cx_, cy_, cz_, rad_;
};

}  // namespace pt

#pragma once
// Math vocabulary: GLM aliases and the float utilities the numerics rules of DESIGN.md need.
#include "core/macros.hpp"

#include <glm/glm.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace pt {

using Vec2 = glm::vec2;
using Vec3 = glm::vec3;
using Vec4 = glm::vec4;
using DVec3 = glm::dvec3;
using Mat4 = glm::dmat4;  // scene transforms are composed in double, applied once at load

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr float kInvPi = 0.31830988618379067154f;
inline constexpr float kInf = std::numeric_limits<float>::infinity();

/// Bound on the relative error of n chained float operations (pbrt-v3 3.9.1).
constexpr float gamma(int n) {
  constexpr float eps = std::numeric_limits<float>::epsilon() * 0.5f;
  return (n * eps) / (1 - n * eps);
}

inline uint32_t float_to_bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}
inline float bits_to_float(uint32_t u) {
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
inline float next_float_up(float v) {
  if (std::isinf(v) && v > 0.f) return v;
  if (v == -0.f) v = 0.f;
  uint32_t ui = float_to_bits(v);
  ui = v >= 0 ? ui + 1 : ui - 1;
  return bits_to_float(ui);
}
inline float next_float_down(float v) {
  if (std::isinf(v) && v < 0.f) return v;
  if (v == 0.f) v = -0.f;
  uint32_t ui = float_to_bits(v);
  ui = v > 0 ? ui - 1 : ui + 1;
  return bits_to_float(ui);
}

inline bool all_finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
/// fmax's rule (a NaN operand gives way to the other) by selects, so loops of it vectorize and no
/// libm call is made.
inline float max_ignoring_nan(float a, float b) { return (a > b || b != b) ? a : b; }
/// c ? a : b per component (a select of each, so loops of it vectorize).
/// The components of v into row i of three SoA rows.
inline void store3(float* x, float* y, float* z, size_t i, const Vec3& v) {
  x[i] = v.x;
  y[i] = v.y;
  z[i] = v.z;
}
inline Vec3 select3(bool c, const Vec3& a, const Vec3& b) { return Vec3(c ? a.x : b.x, c ? a.y : b.y, c ? a.z : b.z); }
inline float max_component(const Vec3& v) { return max_ignoring_nan(v.x, max_ignoring_nan(v.y, v.z)); }
/// Whether some component is positive: max_component(v) > 0 (NaN components count as not
/// positive either way), written as the comparisons it amounts to, which vectorize where the
/// select chain of max_component did not (the shade stage's continuation loop).
inline bool any_positive(const Vec3& v) { return (v.x > 0.f) | (v.y > 0.f) | (v.z > 0.f); }
inline float luminance(const Vec3& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

/// Move a surface point off the surface along the geometric normal n, by an amount that scales
/// with the magnitude of p: Waechter & Binder, "A Fast and Robust Method for Avoiding
/// Self-Intersection", Ray Tracing Gems ch. 6 (integer ulp offset, float fallback near 0).
/// `scale` is the scene's coordinate magnitude: the paper's constants assume scenes of size ~1, so
/// the near-zero threshold and the float fallback scale with it (a scene scaled by 1e-4 would
/// otherwise be offset by 1e-5, a tenth of its size).
inline Vec3 offset_ray_origin(const Vec3& p, const Vec3& n, float scale = 1.f) {
  const float kOrigin = (1.0f / 32.0f) * scale;
  const float kFloatScale = (1.0f / 65536.0f) * scale;
  constexpr float kIntScale = 256.0f;
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    int of_i = static_cast<int>(kIntScale * n[i]);
    int32_t bits;
    std::memcpy(&bits, &p[i], 4);
    bits += (p[i] < 0) ? -of_i : of_i;
    float p_i;
    std::memcpy(&p_i, &bits, 4);
    out[i] = std::fabs(p[i]) < kOrigin ? p[i] + kFloatScale * n[i] : p_i;
  }
  return out;
}

/// The `scale` argument of offset_ray_origin for a scene with these bounds.
inline float offset_scale(const Vec3& lo, const Vec3& hi) {
  float m = 0.f;
  for (int i = 0; i < 3; ++i) m = std::fmax(m, std::fmax(std::fabs(lo[i]), std::fabs(hi[i])));
  return std::isfinite(m) && m > 1e-30f ? m : 1.f;
}

/// Orthonormal basis around a unit vector: Duff et al. 2017, "Building an Orthonormal Basis,
/// Revisited", JCGT 6(1).
PT_FORCEINLINE void make_frame(const Vec3& n, Vec3& t, Vec3& b) {
  float sign = std::copysign(1.0f, n.z);
  float a = -1.0f / (sign + n.z);
  float bb = n.x * n.y * a;
  t = Vec3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  b = Vec3(bb, sign + n.y * n.y * a, -n.y);
}

struct Ray {
  Vec3 o;
  Vec3 d;
  float tmin = 0.f;
  float tmax = kInf;
};

}  // namespace pt

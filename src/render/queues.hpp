#pragma once
// SoA queues of the wavefront. Each queue's fields are declared once, as an X-macro list, so the
// arrays can never drift apart (STYLE.md).
#include "core/math.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace pt {

#define PT_DECLARE_FIELD(type, name) std::vector<type> name;
#define PT_RESIZE_FIELD(type, name) name.resize(n);
#define PT_COPY_FIELD(type, name) name[dst] = name[src];

/// Defines clear/resize/move_element for a queue struct from its field list.
// clang-format off
#define PT_QUEUE_BODY(FIELDS)                                       \
  FIELDS(PT_DECLARE_FIELD)                                          \
  size_t count = 0;                                                 \
  size_t size() const { return count; }                             \
  bool empty() const { return count == 0; }                         \
  void clear() { count = 0; }                                       \
  void reserve_slots(size_t n) {                                    \
    if (capacity_ >= n) return;                                     \
    FIELDS(PT_RESIZE_FIELD)                                         \
    capacity_ = n;                                                  \
  }                                                                 \
  /** Room for k more elements without reallocating (capacity at least doubles). */ \
  void ensure_room(size_t k) {                                      \
    if (count + k > capacity_) reserve_slots(count + k > 2 * capacity_ ? count + k : 2 * capacity_); \
  }                                                                 \
  size_t grow_one() {                                               \
    if (count == capacity_) reserve_slots(capacity_ ? 2 * capacity_ : 256); \
    return count++;                                                 \
  }                                                                 \
  void move_element(size_t src, size_t dst) { FIELDS(PT_COPY_FIELD) } \
                                                                    \
 private:                                                           \
  size_t capacity_ = 0;                                             \
                                                                    \
 public:
// clang-format on

/// Rays to trace: origin, direction, tmax, and the path they belong to.
#define PT_RAY_FIELDS(X) X(float, ox) X(float, oy) X(float, oz) X(float, dx) X(float, dy) X(float, dz) X(float, tmax) X(uint32_t, path)
struct RayQueue {
  PT_QUEUE_BODY(PT_RAY_FIELDS)
  void push(const Ray& r, uint32_t p) {
    size_t i = grow_one();
    store3(ox.data(), oy.data(), oz.data(), i, r.o);
    store3(dx.data(), dy.data(), dz.data(), i, r.d);
    tmax[i] = r.tmax;
    path[i] = p;
  }
  Ray ray(size_t i) const {
    Ray r;
    r.o = Vec3(ox[i], oy[i], oz[i]);
    r.d = Vec3(dx[i], dy[i], dz[i]);
    r.tmin = 0.f;
    r.tmax = tmax[i];
    return r;
  }
};

/// Closest-hit answers, index-parallel to a RayQueue, with the hit's material (0 for a miss), as
/// pbrt-v4's intersection kernel hands the material on.
#define PT_HIT_FIELDS(X) X(float, t) X(uint32_t, prim) X(float, b1) X(float, b2) X(uint32_t, material)
struct HitQueue {
  PT_QUEUE_BODY(PT_HIT_FIELDS)
};

/// Path state: throughput, radiance so far, where it came from, how deep it is, and the solid-angle
/// pdf of the BSDF sample that made its current ray and the shading normal of the vertex it left
/// (for MIS when that ray finds a light).
// clang-format off
#define PT_PATH_FIELDS(X)                                                            \
  X(float, beta_r) X(float, beta_g) X(float, beta_b) X(float, L_r) X(float, L_g) X(float, L_b) \
  X(uint32_t, pixel) X(uint32_t, sample) X(uint32_t, depth) X(uint8_t, specular) X(float, bsdf_pdf)     \
  X(float, from_nx) X(float, from_ny) X(float, from_nz)
// clang-format on
struct PathQueue {
  PT_QUEUE_BODY(PT_PATH_FIELDS)
  Vec3 beta(size_t i) const { return Vec3(beta_r[i], beta_g[i], beta_b[i]); }
  Vec3 radiance(size_t i) const { return Vec3(L_r[i], L_g[i], L_b[i]); }
  void set_beta(size_t i, const Vec3& b) { store3(beta_r.data(), beta_g.data(), beta_b.data(), i, b); }
  void add_radiance(size_t i, const Vec3& c) {
    L_r[i] += c.x;
    L_g[i] += c.y;
    L_b[i] += c.z;
  }
  void set_radiance(size_t i, const Vec3& L) { store3(L_r.data(), L_g.data(), L_b.data(), i, L); }
  Vec3 from_normal(size_t i) const { return Vec3(from_nx[i], from_ny[i], from_nz[i]); }
  void set_from_normal(size_t i, const Vec3& n) { store3(from_nx.data(), from_ny.data(), from_nz.data(), i, n); }
  /// A new path of (pixel, sample) at the camera: throughput 1, no radiance, depth 0. The one way a
  /// path starts; returns its index.
  size_t start(uint32_t px, uint32_t s) {
    const size_t i = grow_one();
    reset(i, 1);
    pixel[i] = px;
    sample[i] = s;
    return i;
  }
  /// Paths [i0, i0 + n) at their start (every field but pixel and sample): throughput 1, no
  /// radiance, depth 0, no bounce yet.
  void reset(size_t i0, size_t n) {
    const size_t i1 = i0 + n;
    for (float* v : {beta_r.data(), beta_g.data(), beta_b.data()}) std::fill(v + i0, v + i1, 1.f);
    for (float* v : {L_r.data(), L_g.data(), L_b.data(), bsdf_pdf.data(), from_nx.data(), from_ny.data(), from_nz.data()})
      std::fill(v + i0, v + i1, 0.f);
    std::fill(depth.data() + i0, depth.data() + i1, 0u);
    std::fill(specular.data() + i0, specular.data() + i1, uint8_t(0));
  }
  /// Path i, at depth `bounce`, takes a BSDF sample: its new throughput, the sample's solid-angle
  /// pdf (0 for a delta lobe, specular) and the shading normal it leaves from (MIS against area
  /// lights it finds). The caller passes the depth it read: a store, not a reload of the row.
  void advance(size_t i, uint32_t bounce, const Vec3& new_beta, float pdf, bool delta, const Vec3& from) {
    set_beta(i, new_beta);
    depth[i] = bounce + 1;
    specular[i] = delta ? 1 : 0;
    bsdf_pdf[i] = pdf;
    set_from_normal(i, from);
  }
};

/// Shadow rays (any-hit: add `contrib` when unoccluded) and, with -H, probe rays (closest hit:
/// add `contrib` times the emitted radiance found).
#define PT_SHADOW_FIELDS(X) PT_RAY_FIELDS(X) X(float, cr) X(float, cg) X(float, cb)
struct ShadowQueue {
  PT_QUEUE_BODY(PT_SHADOW_FIELDS)
  void push(const Ray& r, uint32_t p, const Vec3& c) {
    size_t i = grow_one();
    store3(ox.data(), oy.data(), oz.data(), i, r.o);
    store3(dx.data(), dy.data(), dz.data(), i, r.d);
    tmax[i] = r.tmax;
    path[i] = p;
    store3(cr.data(), cg.data(), cb.data(), i, c);
  }
  Ray ray(size_t i) const {
    Ray r;
    r.o = Vec3(ox[i], oy[i], oz[i]);
    r.d = Vec3(dx[i], dy[i], dz[i]);
    r.tmax = tmax[i];
    return r;
  }
  Vec3 contrib(size_t i) const { return Vec3(cr[i], cg[i], cb[i]); }
};

}  // namespace pt

#include "render/debug_modes.hpp"

#include "core/log.hpp"
#include "render/vertex_rules.hpp"

#include <algorithm>

namespace pt {

BoxOverlay boxes_at_depth(const Bvh& bvh, int level) {
  BoxOverlay out;
  if (ref::is_empty(bvh.root)) return out;
  if (level == 0) {
    out.boxes.push_back(bvh.bounds);
  } else if (!ref::is_leaf(bvh.root)) {
    std::vector<ChildRef> nodes{bvh.root};
    for (int d = 1; d <= level && !nodes.empty(); ++d) {
      std::vector<ChildRef> next;
      for (ChildRef n : nodes) {
        const WideNode& node = bvh.node(n);
        for (int k = 0; k < kNodeWidth; ++k) {
          const ChildRef c = node.child[k];
          if (ref::is_empty(c)) continue;
          if (d == level) {
            Bounds3 b;
            b.lo = Vec3(node.bounds[0][k], node.bounds[2][k], node.bounds[4][k]);
            b.hi = Vec3(node.bounds[1][k], node.bounds[3][k], node.bounds[5][k]);
            out.boxes.push_back(b);
          } else if (!ref::is_leaf(c)) {
            next.push_back(c);
          }
        }
      }
      nodes.swap(next);
    }
  }
  // Hues a golden angle apart: neighbours in the list (siblings) never share a colour.
  for (size_t i = 0; i < out.boxes.size(); ++i) {
    const float h = std::fmod(float(i) * 0.618034f, 1.f) * 6.f;
    const float f = h - std::floor(h), v = 1.f, s = 0.8f;
    const float p = v * (1 - s), q = v * (1 - s * f), u = v * (1 - s * (1 - f));
    const int sector = int(h) % 6;
    const Vec3 rgb = sector == 0   ? Vec3(v, u, p)
                     : sector == 1 ? Vec3(q, v, p)
                     : sector == 2 ? Vec3(p, v, u)
                     : sector == 3 ? Vec3(p, q, v)
                     : sector == 4 ? Vec3(u, p, v)
                                   : Vec3(v, p, q);
    out.colours.push_back(rgb);
  }
  return out;
}

namespace {

/// The colour of the nearest box edge the ray passes within `width(t)` of before t_max, if any:
/// the ray enters or leaves a box at a face point, which lies on an edge when a second coordinate
/// is at that box's bound too.
bool box_edge(const BoxOverlay& o, const Ray& r, float t_max, float width_per_t, Vec3& colour) {
  float best = t_max;
  bool found = false;
  for (size_t i = 0; i < o.boxes.size(); ++i) {
    const Bounds3& b = o.boxes[i];
    float t0 = 0.f, t1 = t_max;
    for (int a = 0; a < 3; ++a) {
      const float inv = 1.f / r.d[a];
      float tn = (b.lo[a] - r.o[a]) * inv, tf = (b.hi[a] - r.o[a]) * inv;
      if (tn > tf) std::swap(tn, tf);
      t0 = std::fmax(t0, tn);
      t1 = std::fmin(t1, tf);
    }
    if (!(t0 <= t1)) continue;
    for (float t : {t0, t1}) {
      if (!(t > 0.f) || t >= best) continue;
      const Vec3 p = r.o + t * r.d;
      const float w = width_per_t * t;
      int on = 0;
      for (int a = 0; a < 3; ++a) on += std::fabs(p[a] - b.lo[a]) <= w || std::fabs(p[a] - b.hi[a]) <= w;
      if (on >= 2) {
        best = t;
        colour = o.colours[i];
        found = true;
      }
    }
  }
  return found;
}

}  // namespace

void debug_tile(const StageContext& ctx, const Tile& t, RgbImage& img, std::vector<float>& cost, TraceCounters& c,
                const BoxOverlay* boxes) {
  const RenderSettings& settings = *ctx.settings;
  // A pixel's width at distance 1 along a ray (|d| = 1): the lines are about 1.5 pixels wide.
  const float width_per_t = 1.5f * 2.f * ctx.camera->tan_half_v / float(settings.height) * 0.5f;
  for (int y = t.y0; y < t.y1; ++y)
    for (int x = t.x0; x < t.x1; ++x) {
      const uint32_t pixel = uint32_t(y) * uint32_t(settings.width) + uint32_t(x);
      Vec3 sum(0.f);
      float csum = 0.f;
      for (int s = 0; s < settings.spp; ++s) {
        const Ray r = camera_ray(ctx, pixel, uint32_t(s));
        const uint64_t before = c.nodes_visited + c.prim_tests;
        const Hit h = ctx.tree.closest(r, c);
        ++c.camera_rays;
        csum += float(c.nodes_visited + c.prim_tests - before);
        Vec3 edge;
        if (boxes && box_edge(*boxes, r, h.valid() ? h.t : kInf, width_per_t * glm::length(r.d), edge))
          sum += edge;
        else if (h.valid())
          sum += surface_point(*ctx.scene, r, h).ns * 0.5f + Vec3(0.5f);
      }
      img.at(x, y) = sum / float(settings.spp);
      cost[pixel] = csum / float(settings.spp);
    }
}

void bvh_cost_map(const std::vector<float>& cost, RgbImage& img) {
  float mx = 0.f;
  double mean = 0;
  for (float v : cost) {
    mx = std::max(mx, v);
    mean += v;
  }
  mean /= double(std::max<size_t>(1, cost.size()));
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const float v = mx > 0 ? cost[size_t(y) * size_t(img.width) + size_t(x)] / mx : 0.f;
      const float s4 = v * 4.f;
      img.at(x, y) = s4 < 1 ? Vec3(0, s4, 1) : s4 < 2 ? Vec3(0, 1, 2 - s4) : s4 < 3 ? Vec3(s4 - 2, 1, 0) : Vec3(1, 4 - s4, 0);
    }
  log_line(
      "BVH cost map: blue = 0, cyan = %.0f, green = %.0f, yellow = %.0f, red = %.0f node visits + primitive tests per camera ray (mean "
      "%.1f)",
      mx * 0.25f, mx * 0.5f, mx * 0.75f, mx, mean);
}

}  // namespace pt

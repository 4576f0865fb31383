#pragma once
// Embree 3 as the benchmarks' baseline (bench_traverse, bench_render): the scene's triangles (and
// spheres) built at a chosen quality, rtcIntersect1 / rtcOccluded1 one ray per call. Only when libembree-dev is
// installed (PT_HAVE_EMBREE); never linked into the renderer.
#ifdef PT_HAVE_EMBREE
#include "accel/intersect.hpp"
#include "scene/scene.hpp"

#include <embree3/rtcore.h>

#include <cstdint>
#include <string>
#include <vector>

namespace pt::bench {

struct EmbreeScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  RTCBuildQuality quality = RTC_BUILD_QUALITY_HIGH;
  std::string accel;
  /// The scene's triangles (those with keep[t] != 0 where keep is given) as geometry 0, its spheres
  /// as geometry 1.
  void build(const Scene& s, int threads, const std::vector<uint8_t>* keep = nullptr) {
    release();
    std::string cfg = "threads=" + std::to_string(threads);
    if (!accel.empty()) cfg += ",tri_accel=" + accel;
    device = rtcNewDevice(cfg.c_str());
    scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, quality);
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, quality);
    float* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, s.tris.vertex_count()));
    for (size_t i = 0; i < s.tris.vertex_count(); ++i) {
      v[3 * i] = s.tris.px[i];
      v[3 * i + 1] = s.tris.py[i];
      v[3 * i + 2] = s.tris.pz[i];
    }
    size_t n = 0;
    for (size_t t = 0; t < s.tris.size(); ++t) n += !keep || (*keep)[t];
    uint32_t* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, n));
    for (size_t t = 0, k = 0; t < s.tris.size(); ++t) {
      if (keep && !(*keep)[t]) continue;
      idx[3 * k] = s.tris.i0[t];
      idx[3 * k + 1] = s.tris.i1[t];
      idx[3 * k + 2] = s.tris.i2[t];
      ++k;
    }
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(scene, g, 0);
    rtcReleaseGeometry(g);
    if (s.spheres.size() > 0) {
      // The spheres as Embree's ray-oriented point spheres (x, y, z, radius): geometry 1.
      RTCGeometry sg = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      float* p = static_cast<float*>(rtcSetNewGeometryBuffer(sg, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, s.spheres.size()));
      for (size_t i = 0; i < s.spheres.size(); ++i) {
        p[4 * i] = s.spheres.cx[i];
        p[4 * i + 1] = s.spheres.cy[i];
        p[4 * i + 2] = s.spheres.cz[i];
        p[4 * i + 3] = s.spheres.r[i];
      }
      rtcCommitGeometry(sg);
      rtcAttachGeometryByID(scene, sg, 1);
      rtcReleaseGeometry(sg);
    }
    rtcCommitScene(scene);
  }
  void release() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
    scene = nullptr;
    device = nullptr;
  }
  ~EmbreeScene() { release(); }
  Hit closest(const Ray& r) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = r.o.x;
    rh.ray.org_y = r.o.y;
    rh.ray.org_z = r.o.z;
    rh.ray.dir_x = r.d.x;
    rh.ray.dir_y = r.d.y;
    rh.ray.dir_z = r.d.z;
    rh.ray.tnear = r.tmin;
    rh.ray.tfar = r.tmax;
    rh.ray.mask = 0xffffffffu;
    rh.ray.flags = 0;
    rh.ray.time = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &ctx, &rh);
    Hit h;
    if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
      h.t = rh.ray.tfar;
      h.prim = (rh.hit.geomID == 1 ? PrimId::sphere(rh.hit.primID) : PrimId::triangle(rh.hit.primID)).bits;
    }
    return h;
  }
  bool occluded(const Ray& r) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay ray;
    ray.org_x = r.o.x;
    ray.org_y = r.o.y;
    ray.org_z = r.o.z;
    ray.dir_x = r.d.x;
    ray.dir_y = r.d.y;
    ray.dir_z = r.d.z;
    ray.tnear = r.tmin;
    ray.tfar = r.tmax;
    ray.mask = 0xffffffffu;
    ray.flags = 0;
    ray.time = 0;
    rtcOccluded1(scene, &ctx, &ray);
    return ray.tfar < 0.f;
  }
};

}  // namespace pt::bench
#endif

#pragma once
// The three benchmark ray sets of RAYS.md (primary, diffuse, shadow), generated bit-exactly, and
// the 40-byte ray/hit record layout.
#include "core/math.hpp"
#include "scene/scene.hpp"

#include <string>
#include <vector>

namespace pt {

struct RayRecord {
  float org[3], dir[3];
  float tnear, tfar;
  float hit_t;
  uint32_t prim;
};
static_assert(sizeof(RayRecord) == 40, "RAYS.md record");

struct PrimaryCamera {
  DVec3 eye, target, up{0, 1, 0};
  enum { VFov, HFov, Cs184 } mode = VFov;
  double vfov = 30, hfov = 0, cs184_h = 0, cs184_v = 0;
  bool has_eye = false;
};

/// Default camera of RAYS.md: centre, eye 2.5 diagonals along +Z, vfov 30.
PrimaryCamera default_primary_camera(const Scene& mesh);
/// The `cs184app` line of a .cam file (empty optional -> default camera).
bool read_cam_file(const std::string& path, PrimaryCamera& cam);

std::vector<RayRecord> make_primary(const Scene& mesh, const PrimaryCamera& cam, int w, int h);
std::vector<RayRecord> make_diffuse(const Scene& mesh, size_t n, uint64_t seed = 42);
/// Uses the diffuse rays' float origins (and their normals for the dist == 0 case).
std::vector<RayRecord> make_shadow(const Scene& mesh, const std::vector<RayRecord>& diffuse, uint64_t seed = 42);

/// The benchmarks' large mesh: a displaced lat-long sphere of about target_tris triangles (radius
/// about 1 around the origin), one default material, finalized.
Scene generated_mesh(size_t target_tris);

/// The records as rays (origin, direction, tnear, tfar).
std::vector<Ray> to_rays(const std::vector<RayRecord>& rec);

bool write_rays(const std::string& path, const std::vector<RayRecord>& rays);
std::vector<RayRecord> read_rays(const std::string& path);

}  // namespace pt

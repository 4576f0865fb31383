// Compiled with -fno-tree-vectorize -ffp-contract=off: every operation in the order RAYS.md gives.
#include "raysets.hpp"

#include "core/rng.hpp"
#include "core/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace pt {

namespace {

constexpr double kPiD = 3.141592653589793;

struct D3 {
  double x, y, z;
};
D3 sub(D3 a, D3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
D3 cross(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double length(D3 v) { return std::sqrt((v.x * v.x + v.y * v.y) + v.z * v.z); }
D3 normalize(D3 v) {
  double l = length(v);
  return {v.x / l, v.y / l, v.z / l};
}
D3 vtx(const Scene& s, uint32_t i) { return {double(s.tris.px[i]), double(s.tris.py[i]), double(s.tris.pz[i])}; }

struct Mesh {
  std::vector<double> cdf;
  double total = 0;
  D3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  D3 center{}, ext{};
  double diag = 0;
};

Mesh prepare(const Scene& s) {
  Mesh m;
  m.cdf.resize(s.tris.size());
  double acc = 0;
  for (size_t k = 0; k < s.tris.size(); ++k) {
    D3 v0 = vtx(s, s.tris.i0[k]), v1 = vtx(s, s.tris.i1[k]), v2 = vtx(s, s.tris.i2[k]);
    for (D3 v : {v0, v1, v2}) {
      m.lo = {std::min(m.lo.x, v.x), std::min(m.lo.y, v.y), std::min(m.lo.z, v.z)};
      m.hi = {std::max(m.hi.x, v.x), std::max(m.hi.y, v.y), std::max(m.hi.z, v.z)};
    }
    double area = 0.5 * length(cross(sub(v1, v0), sub(v2, v0)));
    acc = acc + area;
    m.cdf[k] = acc;
  }
  m.total = acc;
  m.center = {0.5 * (m.lo.x + m.hi.x), 0.5 * (m.lo.y + m.hi.y), 0.5 * (m.lo.z + m.hi.z)};
  m.ext = sub(m.hi, m.lo);
  m.diag = length(m.ext);
  return m;
}

void surface_sample(const Scene& s, const Mesh& m, Pcg32& rng, D3& P, D3& N) {
  double u0 = rng.u01(), u1 = rng.u01(), u2 = rng.u01();
  double x = u0 * m.total;
  size_t k = size_t(std::upper_bound(m.cdf.begin(), m.cdf.end(), x) - m.cdf.begin());
  if (k == m.cdf.size()) k = m.cdf.size() - 1;
  D3 v0 = vtx(s, s.tris.i0[k]), v1 = vtx(s, s.tris.i1[k]), v2 = vtx(s, s.tris.i2[k]);
  double sq = std::sqrt(u1);
  double b0 = 1 - sq, b1 = sq * (1 - u2), b2 = sq * u2;
  P = {(b0 * v0.x + b1 * v1.x) + b2 * v2.x, (b0 * v0.y + b1 * v1.y) + b2 * v2.y, (b0 * v0.z + b1 * v1.z) + b2 * v2.z};
  N = normalize(cross(sub(v1, v0), sub(v2, v0)));
}

RayRecord record(D3 o, D3 d, float tnear, float tfar) {
  RayRecord r;
  r.org[0] = float(o.x);
  r.org[1] = float(o.y);
  r.org[2] = float(o.z);
  r.dir[0] = float(d.x);
  r.dir[1] = float(d.y);
  r.dir[2] = float(d.z);
  r.tnear = tnear;
  r.tfar = tfar;
  r.hit_t = kInf;
  r.prim = 0xffffffffu;
  return r;
}

}  // namespace

PrimaryCamera default_primary_camera(const Scene& mesh) {
  Mesh m = prepare(mesh);
  PrimaryCamera c;
  c.target = DVec3(m.center.x, m.center.y, m.center.z);
  c.eye = DVec3(m.center.x, m.center.y, m.center.z + 2.5 * m.diag);
  c.up = DVec3(0, 1, 0);
  c.mode = PrimaryCamera::VFov;
  c.vfov = 30;
  return c;
}

bool read_cam_file(const std::string& path, PrimaryCamera& c) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string tag;
    ss >> tag;
    if (tag != "cs184app") continue;
    std::string opt;
    while (ss >> opt) {
      if (opt == "--eye")
        ss >> c.eye.x >> c.eye.y >> c.eye.z;
      else if (opt == "--target")
        ss >> c.target.x >> c.target.y >> c.target.z;
      else if (opt == "--up")
        ss >> c.up.x >> c.up.y >> c.up.z;
      else if (opt == "--fov-cs184") {
        ss >> c.cs184_h >> c.cs184_v;
        c.mode = PrimaryCamera::Cs184;
      }
    }
    c.has_eye = true;
    return true;
  }
  return false;
}

std::vector<RayRecord> make_primary(const Scene& mesh, const PrimaryCamera& cam, int W, int H) {
  D3 E{cam.eye.x, cam.eye.y, cam.eye.z}, C{cam.target.x, cam.target.y, cam.target.z}, U{cam.up.x, cam.up.y, cam.up.z};
  D3 F = normalize(sub(C, E));
  D3 R = normalize(cross(F, U));
  D3 Up = cross(R, F);
  double aspect = double(W) / double(H);
  double th, tv;
  if (cam.mode == PrimaryCamera::VFov) {
    tv = std::tan(((cam.vfov * kPiD) / 180) / 2);
    th = tv * aspect;
  } else if (cam.mode == PrimaryCamera::HFov) {
    th = std::tan(((cam.hfov * kPiD) / 180) / 2);
    tv = th / aspect;
  } else {
    double h = cam.cs184_h, v = cam.cs184_v;
    double ar1 = std::tan(((h * kPiD) / 180) / 2) / std::tan(((v * kPiD) / 180) / 2);
    if (ar1 < aspect)
      h = 2 * std::atan(std::tan(((v * kPiD) / 180) / 2) * aspect) * 180 / kPiD;
    else if (ar1 > aspect)
      v = 2 * std::atan(std::tan(((h * kPiD) / 180) / 2) / aspect) * 180 / kPiD;
    th = std::tan(((h * kPiD) / 180) / 2);
    tv = std::tan(((v * kPiD) / 180) / 2);
  }
  (void)mesh;
  std::vector<RayRecord> out(size_t(W) * size_t(H));
  for (int py = 0; py < H; ++py)
    for (int px = 0; px < W; ++px) {
      double sx = ((2 * (px + 0.5)) / W - 1) * th;
      double sy = (1 - (2 * (py + 0.5)) / H) * tv;
      D3 D = normalize({(F.x + sx * R.x) + sy * Up.x, (F.y + sx * R.y) + sy * Up.y, (F.z + sx * R.z) + sy * Up.z});
      out[size_t(py) * size_t(W) + size_t(px)] = record(E, D, 0.f, kInf);
    }
  return out;
}

std::vector<RayRecord> make_diffuse(const Scene& mesh, size_t n, uint64_t seed) {
  Mesh m = prepare(mesh);
  Pcg32 A(seed, 1);
  std::vector<RayRecord> out(n);
  const double eps = 1e-4 * m.diag;
  for (size_t i = 0; i < n; ++i) {
    D3 P, N;
    surface_sample(mesh, m, A, P, N);
    D3 O{P.x + eps * N.x, P.y + eps * N.y, P.z + eps * N.z};
    double u3 = A.u01(), u4 = A.u01();
    double r = std::sqrt(u3), phi = (2 * kPiD) * u4;
    double lx = r * std::cos(phi), ly = r * std::sin(phi), lz = std::sqrt(std::max(0.0, 1 - u3));
    double sign = std::copysign(1.0, N.z);
    double a = -1 / (sign + N.z);
    double b = (N.x * N.y) * a;
    D3 T{1 + ((sign * N.x) * N.x) * a, sign * b, -sign * N.x};
    D3 B{b, sign + (N.y * N.y) * a, -N.y};
    D3 D = normalize({(lx * T.x + ly * B.x) + lz * N.x, (lx * T.y + ly * B.y) + lz * N.y, (lx * T.z + ly * B.z) + lz * N.z});
    out[i] = record(O, D, 0.f, kInf);
  }
  return out;
}

std::vector<RayRecord> make_shadow(const Scene& mesh, const std::vector<RayRecord>& diffuse, uint64_t seed) {
  Mesh m = prepare(mesh);
  Pcg32 A(seed, 1), B(seed, 2);
  std::vector<RayRecord> out(diffuse.size());
  for (size_t i = 0; i < diffuse.size(); ++i) {
    // Replay stream A to recover the origin's normal (for the dist == 0 case).
    D3 P, N;
    surface_sample(mesh, m, A, P, N);
    A.u01();
    A.u01();
    D3 o{double(diffuse[i].org[0]), double(diffuse[i].org[1]), double(diffuse[i].org[2])};
    D3 Q, NQ;
    surface_sample(mesh, m, B, Q, NQ);
    D3 V = sub(Q, o);
    double dist = length(V);
    RayRecord r;
    if (dist == 0) {
      r = record(o, N, 0.f, 0.f);
    } else {
      r = record(o, {V.x / dist, V.y / dist, V.z / dist}, 0.f, float(0.999 * dist));
    }
    std::memcpy(r.org, diffuse[i].org, 12);
    out[i] = r;
  }
  return out;
}

bool write_rays(const std::string& path, const std::vector<RayRecord>& rays) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(rays.data()), std::streamsize(rays.size() * sizeof(RayRecord)));
  return bool(f);
}

std::vector<RayRecord> read_rays(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(FileLoc{path, 0, ""}, "cannot open ray file");
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.size() % sizeof(RayRecord)) throw InputError(FileLoc{path, 0, ""}, "size is not a multiple of 40");
  std::vector<RayRecord> r(bytes.size() / sizeof(RayRecord));
  std::memcpy(r.data(), bytes.data(), bytes.size());
  return r;
}

Scene generated_mesh(size_t target_tris) {
  // A displaced lat-long sphere: nt x np quads, 2 triangles each.
  size_t np = size_t(std::sqrt(double(target_tris)));
  size_t nt = (target_tris + 2 * np - 1) / (2 * np);
  Scene s;
  s.source = "generated";
  uint32_t m = s.add_material(Material{});
  for (size_t i = 0; i <= nt; ++i)
    for (size_t j = 0; j < np; ++j) {
      double th = kPi * double(i) / double(nt), ph = 2 * kPi * double(j) / double(np);
      double r = 1.0 + 0.08 * std::sin(7 * th) * std::sin(9 * ph) + 0.03 * std::sin(31 * th + 3 * ph);
      s.tris.add_vertex(Vec3(float(r * std::sin(th) * std::cos(ph)), float(r * std::cos(th)), float(r * std::sin(th) * std::sin(ph))));
    }
  for (size_t i = 0; i < nt; ++i)
    for (size_t j = 0; j < np; ++j) {
      uint32_t a = uint32_t(i * np + j), b = uint32_t(i * np + (j + 1) % np), c = uint32_t((i + 1) * np + j),
               d = uint32_t((i + 1) * np + (j + 1) % np);
      s.tris.add_triangle(a, c, b, m);
      s.tris.add_triangle(b, c, d, m);
    }
  s.finalize();
  return s;
}

std::vector<Ray> to_rays(const std::vector<RayRecord>& rec) {
  std::vector<Ray> r(rec.size());
  for (size_t i = 0; i < rec.size(); ++i) {
    r[i].o = Vec3(rec[i].org[0], rec[i].org[1], rec[i].org[2]);
    r[i].d = Vec3(rec[i].dir[0], rec[i].dir[1], rec[i].dir[2]);
    r[i].tmin = rec[i].tnear;
    r[i].tmax = rec[i].tfar;
  }
  return r;
}

}  // namespace pt

// OBJ/MTL loader on tinyobjloader (Debian's libtinyobjloader). Triangulation is ours (fan, in file
// order), so triangle indices match RAYS.md's primID convention.
#include "core/error.hpp"
#include "scene/scene.hpp"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <fstream>
#include <sstream>
#include <unordered_map>

namespace pt {

namespace {

struct Prescan {
  std::vector<int> face_lines;  ///< 1-based line of each 'f' statement, in order
};

/// tinyobjloader reads "nan" and garbage as numbers without complaint; check every 'v'/'vn' value
/// here so the message can name the line.
Prescan prescan(const std::string& text, const std::string& name) {
  Prescan ps;
  int line = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    ++line;
    const char* s = text.c_str() + pos;
    while (*s == ' ' || *s == '\t') ++s;
    bool is_v = s[0] == 'v' && (s[1] == ' ' || s[1] == '\t');
    bool is_vn = s[0] == 'v' && s[1] == 'n' && (s[2] == ' ' || s[2] == '\t');
    if (s[0] == 'f' && (s[1] == ' ' || s[1] == '\t')) ps.face_lines.push_back(line);
    if (is_v || is_vn) {
      const char* q = s + (is_v ? 1 : 2);
      const char* stop = text.c_str() + end;
      for (int k = 0; k < 3; ++k) {
        while (q < stop && (*q == ' ' || *q == '\t')) ++q;
        char* e = nullptr;
        double v = std::strtod(q, &e);
        if (e == q || e > stop)
          throw InputError(FileLoc{name, line, ""}, std::string("expected 3 numbers after '") + (is_v ? "v" : "vn") + "'");
        if (!std::isfinite(v)) throw InputError(FileLoc{name, line, ""}, "NaN or Inf in a coordinate");
        q = e;
      }
    }
    pos = end + 1;
  }
  return ps;
}

class MemoryMtlReader : public tinyobj::MaterialReader {
 public:
  explicit MemoryMtlReader(std::string dir) : dir_(std::move(dir)) {}
  bool operator()(const std::string& matId, std::vector<tinyobj::material_t>* materials, std::map<std::string, int>* matMap,
                  std::string* warn, std::string* err) override {
    std::string path = dir_.empty() ? matId : dir_ + "/" + matId;
    std::ifstream in(path);
    if (!in) {
      if (warn) *warn += "material library '" + path + "' not found; faces use diffuse 0.5\n";
      return false;
    }
    tinyobj::LoadMtl(matMap, materials, &in, warn, err);
    return true;
  }

 private:
  std::string dir_;
};

}  // namespace

Scene load_obj_from_memory(const std::string& text, const std::string& name, const std::string& mtl_dir) {
  Prescan ps = prescan(text, name);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> mats;
  std::string w, e;
  std::istringstream in(text);
  MemoryMtlReader reader(mtl_dir);
  bool ok = tinyobj::LoadObj(&attrib, &shapes, &mats, &w, &e, &in, &reader, /*triangulate=*/false);
  if (!w.empty()) {
    std::istringstream ws(w);
    for (std::string l; std::getline(ws, l);)
      if (!l.empty()) warn(name + ": " + l);
  }
  if (!ok || !e.empty()) throw InputError(FileLoc{name, 0, ""}, "OBJ parse error: " + (e.empty() ? std::string("unknown") : e));

  Scene scene;
  scene.source = name;
  scene.is_cs184 = false;
  for (auto& m : mats) {
    Material mat;
    mat.name = m.name;
    mat.albedo = Vec3(m.diffuse[0], m.diffuse[1], m.diffuse[2]);
    mat.emission = Vec3(m.emission[0], m.emission[1], m.emission[2]);
    // Ke is emission on top of the diffuse BSDF (a lamp can reflect), not a separate kind, and
    // from both sides unless --one-sided-emitters.
    mat.emission_two_sided = true;
    if (!all_finite(mat.albedo) || !all_finite(mat.emission))
      throw InputError(FileLoc{name, 0, "material '" + m.name + "'"}, "NaN or Inf in Kd/Ke");
    scene.add_material(mat);
  }
  uint32_t default_mat = uint32_t(-1);
  auto get_default = [&]() {
    if (default_mat == uint32_t(-1)) {
      Material m;
      m.name = "default (diffuse 0.5)";
      default_mat = scene.add_material(m);
    }
    return default_mat;
  };

  const size_t nv = attrib.vertices.size() / 3, nn = attrib.normals.size() / 3;
  bool any_normals = false;
  for (auto& sh : shapes)
    for (auto& idx : sh.mesh.indices)
      if (idx.normal_index >= 0) any_normals = true;
  TriangleSoA& tris = scene.tris;
  std::unordered_map<uint64_t, uint32_t> vmap;
  if (!any_normals) {
    for (size_t i = 0; i < nv; ++i) tris.add_vertex(Vec3(attrib.vertices[3 * i], attrib.vertices[3 * i + 1], attrib.vertices[3 * i + 2]));
  }
  size_t face_no = 0;
  for (auto& sh : shapes) {
    size_t base = 0;
    for (size_t f = 0; f < sh.mesh.num_face_vertices.size(); ++f, ++face_no) {
      size_t k = sh.mesh.num_face_vertices[f];
      int line = face_no < ps.face_lines.size() ? ps.face_lines[face_no] : 0;
      FileLoc loc{name, line, line ? "" : "face " + std::to_string(face_no + 1)};
      if (k < 3) throw InputError(loc, "a face needs at least 3 vertices");
      std::vector<uint32_t> vs(k);
      for (size_t j = 0; j < k; ++j) {
        const auto& idx = sh.mesh.indices[base + j];
        if (idx.vertex_index < 0 || size_t(idx.vertex_index) >= nv)
          throw InputError(loc,
                           "vertex index " + std::to_string(idx.vertex_index + 1) + " out of range (" + std::to_string(nv) + " vertices)");
        if (idx.normal_index >= 0 && size_t(idx.normal_index) >= nn)
          throw InputError(loc,
                           "normal index " + std::to_string(idx.normal_index + 1) + " out of range (" + std::to_string(nn) + " normals)");
        if (!any_normals) {
          vs[j] = uint32_t(idx.vertex_index);
          continue;
        }
        uint64_t key = (uint64_t(uint32_t(idx.vertex_index)) << 32) | uint32_t(idx.normal_index + 1);
        auto it = vmap.find(key);
        if (it != vmap.end()) {
          vs[j] = it->second;
          continue;
        }
        size_t vi = size_t(idx.vertex_index);
        uint32_t v = tris.add_vertex(Vec3(attrib.vertices[3 * vi], attrib.vertices[3 * vi + 1], attrib.vertices[3 * vi + 2]));
        Vec3 n(0.f);
        if (idx.normal_index >= 0) {
          size_t ni = size_t(idx.normal_index);
          n = Vec3(attrib.normals[3 * ni], attrib.normals[3 * ni + 1], attrib.normals[3 * ni + 2]);
          float len = glm::length(n);
          n = len > 0.f ? n / len : Vec3(0.f);
        }
        tris.nx.push_back(n.x);
        tris.ny.push_back(n.y);
        tris.nz.push_back(n.z);
        vmap.emplace(key, v);
        vs[j] = v;
      }
      int mid = f < sh.mesh.material_ids.size() ? sh.mesh.material_ids[f] : -1;
      uint32_t m = (mid >= 0 && size_t(mid) < mats.size()) ? uint32_t(mid) : get_default();
      for (size_t j = 1; j + 1 < k; ++j) tris.add_triangle(vs[0], vs[j], vs[j + 1], m);
      base += k;
    }
  }
  if (tris.size() == 0) throw InputError(FileLoc{name, 0, ""}, "the OBJ file has no faces");
  scene.finalize();
  return scene;
}

Scene load_obj(const std::string& path) {
  require_regular_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open file: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  std::string dir;
  auto slash = path.find_last_of('/');
  if (slash != std::string::npos) dir = path.substr(0, slash);
  return load_obj_from_memory(ss.str(), path, dir.empty() ? "." : dir);
}

}  // namespace pt

// COLLADA loader for the CS184 subset (scene README: up axis, nested <matrix> nodes, camera, CGL
// lights, materials and spheres, polylist/triangles meshes).
#include "core/error.hpp"
#include "core/file_kind.hpp"
#include "scene/scene.hpp"

#include <pugixml.hpp>

#include <algorithm>
#include <limits>
#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>

namespace pt {

namespace {

class DaeParser {
 public:
  DaeParser(const std::string& text, const std::string& name) : text_(text), name_(name) {
    for (size_t i = 0; i < text_.size(); ++i)
      if (text_[i] == '\n') line_starts_.push_back(i + 1);
  }

  Scene parse();

 private:
  const std::string& text_;
  std::string name_;
  std::vector<size_t> line_starts_{0};
  Scene scene_;
  int up_axis_ = 2;  // 0 X_UP, 1 Y_UP, 2 Z_UP
  std::map<std::string, pugi::xml_node> ids_;
  std::map<std::string, uint32_t> material_ids_;  // material id -> scene material index
  int default_material_ = -1;

  int line_of(const pugi::xml_node& n) const {
    ptrdiff_t off = n.offset_debug();
    if (off < 0) return 0;
    auto it = std::upper_bound(line_starts_.begin(), line_starts_.end(), size_t(off));
    return int(it - line_starts_.begin());
  }
  FileLoc loc(const pugi::xml_node& n, const std::string& element = "") const {
    std::string el = element;
    if (el.empty()) {
      el = std::string("<") + n.name() + ">";
      if (n.attribute("id")) el += " id='" + std::string(n.attribute("id").value()) + "'";
    }
    return FileLoc{name_, line_of(n), el};
  }
  [[noreturn]] void fail(const pugi::xml_node& n, const std::string& msg) const { throw InputError(loc(n), msg); }
  void warn_at(const pugi::xml_node& n, const std::string& msg) const { warn(loc(n).str() + ": " + msg); }

  std::vector<double> numbers(const pugi::xml_node& n, bool require_finite = true) const {
    std::vector<double> out;
    const char* s = n.child_value();
    while (*s) {
      while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') ++s;
      if (!*s) break;
      char* end = nullptr;
      double v = std::strtod(s, &end);
      if (end == s) fail(n, std::string("expected a number, found '") + std::string(s, std::min<size_t>(16, std::strlen(s))) + "'");
      if (require_finite && !std::isfinite(v)) fail(n, "NaN or Inf in a numeric value (value #" + std::to_string(out.size() + 1) + ")");
      if (require_finite && std::fabs(v) > double(std::numeric_limits<float>::max()))
        fail(n, "value #" + std::to_string(out.size() + 1) + " (" + std::string(s, size_t(end - s)) +
                    ") is beyond single precision (at most 3.4e38)");
      out.push_back(v);
      s = end;
    }
    return out;
  }
  std::vector<uint32_t> indices(const pugi::xml_node& n) const {
    std::vector<uint32_t> out;
    const char* s = n.child_value();
    while (*s) {
      while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') ++s;
      if (!*s) break;
      char* end = nullptr;
      long long v = std::strtoll(s, &end, 10);
      if (end == s || v < 0 || v > 0xfffffffeLL) fail(n, "expected a non-negative integer index");
      out.push_back(uint32_t(v));
      s = end;
    }
    return out;
  }
  Vec3 color(const pugi::xml_node& n) const {
    auto v = numbers(n);
    if (v.size() < 3) fail(n, "expected at least 3 colour values, found " + std::to_string(v.size()));
    return Vec3(float(v[0]), float(v[1]), float(v[2]));
  }
  /// Glass and refraction are smooth dielectrics, as in the course's renderer, which ignores
  /// <roughness> too (every CS184 scene gives 0): a rough one is said to render smooth.
  void smooth_only(const pugi::xml_node& bsdf) const {
    const float r = scalar(bsdf.child("roughness"), 0.f);
    if (r != 0.f)
      warn_at(bsdf.child("roughness"), "roughness " + std::to_string(r) + " is not modelled: the surface renders as a smooth dielectric");
  }
  float scalar(const pugi::xml_node& n, float fallback) const {
    if (!n) return fallback;
    auto v = numbers(n);
    if (v.empty()) fail(n, "expected a number");
    return float(v[0]);
  }
  pugi::xml_node by_url(const pugi::xml_node& where, const char* attr) const {
    std::string url = where.attribute(attr).value();
    if (url.empty()) fail(where, std::string("missing attribute '") + attr + "'");
    if (url[0] == '#') url = url.substr(1);
    auto it = ids_.find(url);
    if (it == ids_.end()) fail(where, "reference to unknown id '" + url + "'");
    return it->second;
  }

  Mat4 read_matrix(const pugi::xml_node& m) const {
    auto v = numbers(m);
    if (v.size() != 16) {
      if (v.size() > 16 || v.size() < 12) fail(m, "a <matrix> needs 16 values, found " + std::to_string(v.size()));
      // Documented rule (README, "Scenes"): a short matrix is padded with the identity's
      // trailing entries. CBgems' camera (15 values) keeps its translation and view direction.
      const double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
      warn_at(m, "<matrix> has " + std::to_string(v.size()) + " values instead of 16; padded with the identity's trailing values");
      for (size_t i = v.size(); i < 16; ++i) v.push_back(id[i]);
    }
    Mat4 r(1.0);
    for (int row = 0; row < 4; ++row)
      for (int col = 0; col < 4; ++col) r[col][row] = v[row * 4 + col];
    return r;
  }
  Mat4 up_axis_matrix() const {
    Mat4 r(0.0);
    r[3][3] = 1;
    if (up_axis_ == 2) {  // (x, y, z) -> (-x, z, y)
      r[0][0] = -1;
      r[2][1] = 1;
      r[1][2] = 1;
    } else if (up_axis_ == 0) {  // swap x and y, negate z
      r[1][0] = 1;
      r[0][1] = 1;
      r[2][2] = -1;
    } else {
      r = Mat4(1.0);
    }
    return r;
  }

  /// Every element's id, in document order; iterative (pugixml's sibling and parent links), so any
  /// nesting depth is fine.
  void index_ids(const pugi::xml_node& root) {
    pugi::xml_node n = root.first_child();
    while (n && n != root) {
      if (n.type() == pugi::node_element) {
        if (auto id = n.attribute("id")) ids_.emplace(id.value(), n);
        if (n.first_child()) {
          n = n.first_child();
          continue;
        }
      }
      while (n != root && !n.next_sibling()) n = n.parent();
      if (n != root) n = n.next_sibling();
    }
  }

  uint32_t material_for(const pugi::xml_node& inst_geom);
  Material parse_effect(const pugi::xml_node& effect, const std::string& name);
  void visit(const pugi::xml_node& node, const Mat4& parent);
  void add_light(const pugi::xml_node& light, const Mat4& m, const pugi::xml_node& where);
  void add_camera(const pugi::xml_node& cam, const Mat4& m, const pugi::xml_node& where);
  void add_geometry(const pugi::xml_node& geom, const Mat4& m, uint32_t material, const pugi::xml_node& where);
  void add_mesh(const pugi::xml_node& mesh, const Mat4& m, uint32_t material);
};

Material DaeParser::parse_effect(const pugi::xml_node& effect, const std::string& name) {
  Material mat;
  mat.name = name;
  pugi::xml_node cgl;
  for (auto t : effect.child("extra").children("technique"))
    if (std::string(t.attribute("profile").value()) == "CGL") cgl = t;
  pugi::xml_node bsdf;
  for (auto c : cgl.children())
    if (c.type() == pugi::node_element) {
      bsdf = c;
      break;
    }
  if (bsdf) {
    std::string kind = bsdf.name();
    if (kind == "emission") {
      mat.kind = MaterialKind::Emission;
      mat.albedo = Vec3(0.f);
      auto r = bsdf.child("radiance");
      if (!r) fail(bsdf, "emission material needs <radiance>");
      mat.emission = color(r);
      mat.emission_camera_only = true;
    } else if (kind == "mirror") {
      mat.kind = MaterialKind::Mirror;
      mat.reflectance = bsdf.child("reflectance") ? color(bsdf.child("reflectance")) : Vec3(1.f);
    } else if (kind == "glass") {
      mat.kind = MaterialKind::Glass;
      mat.reflectance = bsdf.child("reflectance") ? color(bsdf.child("reflectance")) : Vec3(1.f);
      mat.transmittance = bsdf.child("transmittance") ? color(bsdf.child("transmittance")) : Vec3(1.f);
      smooth_only(bsdf);
      mat.ior = scalar(bsdf.child("ior"), 1.5f);
    } else if (kind == "refraction") {
      mat.kind = MaterialKind::Refraction;
      mat.transmittance = bsdf.child("transmittance") ? color(bsdf.child("transmittance")) : Vec3(1.f);
      smooth_only(bsdf);
      mat.ior = scalar(bsdf.child("ior"), 1.5f);
    } else if (kind == "microfacet") {
      mat.kind = MaterialKind::Microfacet;
      mat.alpha = scalar(bsdf.child("alpha"), 0.5f);
      mat.eta = bsdf.child("eta") ? color(bsdf.child("eta")) : Vec3(1.f);
      mat.k = bsdf.child("k") ? color(bsdf.child("k")) : Vec3(0.f);
    } else if (kind == "diffuse") {
      mat.kind = MaterialKind::Diffuse;
      if (auto a = bsdf.child("albedo"))
        mat.albedo = color(a);
      else if (auto r = bsdf.child("reflectance"))
        mat.albedo = color(r);
    } else {
      warn_at(bsdf, "unknown CGL material kind '" + kind + "'; using the effect's diffuse colour");
      bsdf = pugi::xml_node();
    }
  }
  if (!bsdf) {
    // profile_COMMON/technique/(phong|lambert|blinn)/diffuse/color
    auto tech = effect.child("profile_COMMON").child("technique");
    pugi::xml_node shader;
    for (const char* s : {"phong", "lambert", "blinn", "constant"})
      if (tech.child(s)) shader = tech.child(s);
    if (auto c = shader.child("diffuse").child("color")) mat.albedo = color(c);
  }
  return mat;
}

uint32_t DaeParser::material_for(const pugi::xml_node& inst_geom) {
  auto im = inst_geom.child("bind_material").child("technique_common").child("instance_material");
  if (!im) {
    if (default_material_ < 0) {
      Material m;
      m.name = "default (diffuse 0.5)";
      default_material_ = int(scene_.add_material(m));
    }
    return uint32_t(default_material_);
  }
  auto mat_node = by_url(im, "target");
  std::string id = mat_node.attribute("id").value();
  auto it = material_ids_.find(id);
  if (it != material_ids_.end()) return it->second;
  Material m;
  auto ie = mat_node.child("instance_effect");
  std::string name = mat_node.attribute("name") ? mat_node.attribute("name").value() : id;
  if (!ie) {
    warn_at(mat_node, "material without <instance_effect>; using diffuse 0.5");
    m.name = name;
  } else {
    m = parse_effect(by_url(ie, "url"), name);
  }
  uint32_t idx = scene_.add_material(m);
  material_ids_[id] = idx;
  return idx;
}

void DaeParser::add_light(const pugi::xml_node& light, const Mat4& m, const pugi::xml_node& where) {
  pugi::xml_node type;
  for (auto t : light.child("extra").children("technique"))
    if (std::string(t.attribute("profile").value()) == "CGL")
      for (auto c : t.children())
        if (c.type() == pugi::node_element && !type) type = c;
  if (!type)
    for (auto c : light.child("technique_common").children())
      if (c.type() == pugi::node_element && !type) type = c;
  if (!type) fail(light, "light has no type (expected area, point, directional, ambient or spot)");
  std::string kind = type.name();
  Light L;
  auto col = type.child("color");
  Vec3 c = col ? color(col) : Vec3(1.f);
  auto pt = [&](double x, double y, double z) { return Vec3(m * glm::dvec4(x, y, z, 1.0)); };
  auto dir = [&](double x, double y, double z) { return Vec3(m * glm::dvec4(x, y, z, 0.0)); };
  if (kind == "area") {
    L.kind = LightKind::Area;
    L.radiance = c;
    L.position = pt(0, 0, 0);
    Vec3 n = dir(0, 0, -1);
    // The unit square of the node transform: full edges T(-1,0,0) and T(0,1,0) about the centre.
    L.edge_u = dir(-1, 0, 0);
    L.edge_v = dir(0, 1, 0);
    Vec3 cr = glm::cross(L.edge_u, L.edge_v);
    L.area = glm::length(cr);
    if (!(L.area > 0.f) || !all_finite(n) || glm::length(n) == 0.f) fail(where, "area light with a degenerate transform");
    L.direction = glm::normalize(n);
  } else if (kind == "point") {
    L.kind = LightKind::Point;
    L.radiance = c;
    L.position = pt(0, 0, 0);
    // The attenuation, from the chosen block or else the common profile's point block (CS184's
    // CGL extra gives only the colour).
    for (pugi::xml_node src : {type, light.child("technique_common").child("point")}) {
      const pugi::xml_node ca = src.child("constant_attenuation"), la = src.child("linear_attenuation"),
                           qa = src.child("quadratic_attenuation");
      if (!ca && !la && !qa) continue;
      L.attenuation = Vec3(scalar(ca, 1.f), scalar(la, 0.f), scalar(qa, 0.f));
      if (!(L.attenuation.x >= 0.f && L.attenuation.y >= 0.f && L.attenuation.z >= 0.f) || !all_finite(L.attenuation) ||
          !(L.attenuation.x + L.attenuation.y + L.attenuation.z > 0.f))
        fail(src, "point light attenuation must be finite, non-negative and not all zero");
      L.attenuation_given = true;
      break;
    }
  } else if (kind == "directional") {
    L.kind = LightKind::Directional;
    L.radiance = c;
    Vec3 d = dir(0, 0, -1);
    if (glm::length(d) == 0.f) fail(where, "directional light with a degenerate transform");
    L.direction = -glm::normalize(d);  // toward the light
  } else if (kind == "ambient") {
    L.kind = LightKind::Ambient;
    L.radiance = c;
    L.direction = Vec3(0, 1, 0);
  } else if (kind == "spot") {
    warn_at(type, "spot lights are not supported; light ignored");
    return;
  } else {
    warn_at(type, "unknown light kind '" + kind + "'; light ignored");
    return;
  }
  scene_.lights.push_back(L);
}

void DaeParser::add_camera(const pugi::xml_node& cam, const Mat4& m, const pugi::xml_node& where) {
  if (scene_.camera.present) {
    warn_at(where, "more than one camera; the first one is used");
    return;
  }
  auto persp = cam.child("optics").child("technique_common").child("perspective");
  if (!persp) fail(cam, "camera without optics/technique_common/perspective");
  CameraDesc& c = scene_.camera;
  float xfov = scalar(persp.child("xfov"), 0.f), yfov = scalar(persp.child("yfov"), 0.f);
  float aspect = scalar(persp.child("aspect_ratio"), 0.f);
  auto deg2rad = [](double d) { return d * 3.14159265358979323846 / 180.0; };
  auto rad2deg = [](double r) { return r * 180.0 / 3.14159265358979323846; };
  if (xfov > 0 && yfov <= 0 && aspect > 0) yfov = float(rad2deg(2 * std::atan(std::tan(deg2rad(xfov) / 2) / aspect)));
  if (yfov > 0 && xfov <= 0 && aspect > 0) xfov = float(rad2deg(2 * std::atan(std::tan(deg2rad(yfov) / 2) * aspect)));
  if (xfov <= 0 && yfov <= 0) {
    xfov = 50.f;
    yfov = 35.f;
    warn_at(persp, "camera without xfov/yfov; using 50 x 35 degrees");
  }
  if (yfov <= 0) yfov = float(rad2deg(2 * std::atan(std::tan(deg2rad(xfov) / 2) * 0.75)));
  if (xfov <= 0) xfov = float(rad2deg(2 * std::atan(std::tan(deg2rad(yfov) / 2) / 0.75)));
  if (!(xfov < 180.f && yfov < 180.f)) fail(persp, "field of view must be below 180 degrees");
  c.hfov = xfov;
  c.vfov = yfov;
  c.znear = scalar(persp.child("znear"), 0.01f);
  c.zfar = scalar(persp.child("zfar"), 1e6f);
  c.position = Vec3(m * glm::dvec4(0, 0, 0, 1));
  Vec3 view = Vec3(m * glm::dvec4(0, 0, -1, 0));
  Vec3 up = Vec3(m * glm::dvec4(0, 1, 0, 0));
  if (!(glm::length(view) > 0.f)) fail(where, "camera transform maps the view direction to zero");
  c.view_dir = glm::normalize(view);
  if (!(glm::length(up) > 0.f) || glm::length(glm::cross(glm::normalize(up), c.view_dir)) < 1e-6f) {
    warn_at(where, "camera up vector is degenerate; using world +Y");
    up = std::fabs(c.view_dir.y) < 0.999f ? Vec3(0, 1, 0) : Vec3(0, 0, 1);
  }
  c.up = glm::normalize(up);
  c.present = true;
}

void DaeParser::add_mesh(const pugi::xml_node& mesh, const Mat4& m, uint32_t material) {
  struct Source {
    std::vector<double> data;
    size_t stride = 3, count = 0;
  };
  std::map<std::string, Source> sources;
  auto get_source = [&](const pugi::xml_node& input) -> const Source& {
    pugi::xml_node src = by_url(input, "source");
    if (std::string(src.name()) == "vertices") {
      auto pos = src.find_child_by_attribute("input", "semantic", "POSITION");
      if (!pos) fail(src, "<vertices> without a POSITION input");
      src = by_url(pos, "source");
    }
    std::string id = src.attribute("id").value();
    auto it = sources.find(id);
    if (it != sources.end()) return it->second;
    Source s;
    auto fa = src.child("float_array");
    if (!fa) fail(src, "<source> without <float_array>");
    s.data = numbers(fa);
    if (auto cnt = fa.attribute("count"); cnt && size_t(cnt.as_ullong()) != s.data.size())
      fail(fa, "count=\"" + std::string(cnt.value()) + "\" but " + std::to_string(s.data.size()) + " values");
    auto acc = src.child("technique_common").child("accessor");
    s.stride = acc ? acc.attribute("stride").as_uint(1) : 3;
    s.count = acc ? acc.attribute("count").as_ullong() : s.data.size() / std::max<size_t>(1, s.stride);
    if (s.stride == 0) fail(acc, "accessor stride 0");
    if (s.count * s.stride > s.data.size())
      fail(acc, "accessor needs " + std::to_string(s.count * s.stride) + " values, array has " + std::to_string(s.data.size()));
    return sources.emplace(id, std::move(s)).first->second;
  };

  glm::dmat3 nm = glm::transpose(glm::inverse(glm::dmat3(m)));
  bool flip = glm::determinant(glm::dmat3(m)) < 0;
  for (auto prim : mesh.children()) {
    std::string pname = prim.name();
    if (pname != "polylist" && pname != "triangles" && pname != "polygons") continue;
    if (pname == "polygons") fail(prim, "<polygons> is not supported (use polylist or triangles)");
    const Source* pos = nullptr;
    const Source* nrm = nullptr;
    int pos_off = -1, nrm_off = -1, stride = 0;
    for (auto in : prim.children("input")) {
      int off = in.attribute("offset").as_int(0);
      stride = std::max(stride, off + 1);
      std::string sem = in.attribute("semantic").value();
      if (sem == "VERTEX") {
        pos = &get_source(in);
        pos_off = off;
      } else if (sem == "NORMAL") {
        nrm = &get_source(in);
        nrm_off = off;
      }
    }
    if (!pos) fail(prim, "no VERTEX input");
    if (pos->stride < 3) fail(prim, "positions need stride 3");
    size_t count = prim.attribute("count").as_ullong();
    std::vector<uint32_t> vcount;
    if (pname == "polylist") {
      auto vc = prim.child("vcount");
      if (!vc) fail(prim, "<polylist> without <vcount>");
      vcount = indices(vc);
      if (vcount.size() != count)
        fail(vc, "polylist count=" + std::to_string(count) + " but vcount has " + std::to_string(vcount.size()) + " entries");
    } else {
      vcount.assign(count, 3);
    }
    auto pnode = prim.child("p");
    std::vector<uint32_t> p = pnode ? indices(pnode) : std::vector<uint32_t>{};
    size_t corners = 0;
    for (auto k : vcount) {
      if (k < 3) fail(prim, "a polygon with fewer than 3 vertices");
      corners += k;
    }
    if (p.size() != corners * size_t(stride))
      fail(pnode ? pnode : prim, "<p> has " + std::to_string(p.size()) + " indices, expected " + std::to_string(corners * size_t(stride)) +
                                     " (" + std::to_string(corners) + " corners x " + std::to_string(stride) + " inputs)");
    if (nrm && nrm->stride < 3) fail(prim, "normals need stride 3");
    std::unordered_map<uint64_t, uint32_t> vmap;
    auto vertex = [&](size_t corner) -> uint32_t {
      uint32_t pi = p[corner * stride + pos_off];
      uint32_t ni = nrm ? p[corner * stride + nrm_off] : 0;
      if (pi >= pos->count)
        fail(pnode, "position index " + std::to_string(pi) + " out of range (" + std::to_string(pos->count) + " positions) at corner " +
                        std::to_string(corner));
      if (nrm && ni >= nrm->count)
        fail(pnode, "normal index " + std::to_string(ni) + " out of range (" + std::to_string(nrm->count) + " normals) at corner " +
                        std::to_string(corner));
      uint64_t key = (uint64_t(pi) << 32) | ni;
      auto it = vmap.find(key);
      if (it != vmap.end()) return it->second;
      const double* d = &pos->data[size_t(pi) * pos->stride];
      glm::dvec4 w = m * glm::dvec4(d[0], d[1], d[2], 1.0);
      uint32_t v = scene_.tris.add_vertex(Vec3(w));
      if (nrm) {
        const double* nd = &nrm->data[size_t(ni) * nrm->stride];
        glm::dvec3 n = nm * glm::dvec3(nd[0], nd[1], nd[2]);
        double len = glm::length(n);
        n = len > 0 ? n / len : glm::dvec3(0, 0, 0);
        scene_.tris.nx.push_back(float(n.x));
        scene_.tris.ny.push_back(float(n.y));
        scene_.tris.nz.push_back(float(n.z));
      }
      vmap.emplace(key, v);
      return v;
    };
    // Mixed meshes: keep the normal arrays aligned with the positions.
    if (!nrm && scene_.tris.has_normals()) fail(prim, "a mesh without normals in a scene whose other meshes have them is not supported");
    if (nrm && !scene_.tris.has_normals() && scene_.tris.vertex_count() > 0)
      fail(prim, "a mesh with normals after meshes without them is not supported");
    size_t corner = 0;
    for (auto k : vcount) {
      uint32_t a = vertex(corner);
      for (uint32_t j = 1; j + 1 < k; ++j) {
        uint32_t b = vertex(corner + j), c = vertex(corner + j + 1);
        if (flip) std::swap(b, c);
        scene_.tris.add_triangle(a, b, c, material);
      }
      corner += k;
    }
  }
}

void DaeParser::add_geometry(const pugi::xml_node& geom, const Mat4& m, uint32_t material, const pugi::xml_node& where) {
  if (auto mesh = geom.child("mesh")) {
    add_mesh(mesh, m, material);
    return;
  }
  for (auto t : geom.child("extra").children("technique")) {
    if (std::string(t.attribute("profile").value()) != "CGL") continue;
    if (auto s = t.child("sphere")) {
      float r = scalar(s.child("radius"), 1.f);
      double scale = glm::length(glm::dvec3(m * glm::dvec4(1, 0, 0, 0)));
      float radius = float(r * scale);
      if (!(radius > 0.f) || !std::isfinite(radius)) fail(s, "sphere radius must be positive and finite");
      scene_.spheres.add(Vec3(m * glm::dvec4(0, 0, 0, 1)), radius, material);
      return;
    }
  }
  warn_at(where, "geometry without <mesh> or CGL <sphere>; ignored");
}

/// The scene graph's deepest nesting of nodes (and instance_node references) that load_dae takes.
constexpr size_t kMaxNodeDepth = 100000;

void DaeParser::visit(const pugi::xml_node& root, const Mat4& parent) {
  // Depth first in document order, with an explicit stack: a frame per node being visited, its
  // transform, and the next child to look at.
  struct Frame {
    pugi::xml_node node, next;
    Mat4 m;
  };
  std::vector<Frame> stack;
  auto enter = [&](const pugi::xml_node& node, const Mat4& outer, const pugi::xml_node& from) {
    if (stack.size() >= kMaxNodeDepth) fail(from, "the scene graph nests more than " + std::to_string(kMaxNodeDepth) + " nodes deep");
    Mat4 m = outer;
    for (auto c : node.children()) {
      const std::string n = c.name();
      if (n == "matrix")
        m = m * read_matrix(c);
      else if (n == "translate" || n == "rotate" || n == "scale" || n == "lookat" || n == "skew")
        fail(c, "<" + n + "> transforms are not supported (only <matrix>)");
    }
    stack.push_back(Frame{node, node.first_child(), m});
  };
  enter(root, parent, root);
  while (!stack.empty()) {
    Frame& f = stack.back();
    if (!f.next) {
      stack.pop_back();
      continue;
    }
    const pugi::xml_node c = f.next;
    f.next = c.next_sibling();
    const Mat4 m = f.m;  // f may move when a frame is pushed
    const std::string n = c.name();
    if (n == "instance_geometry")
      add_geometry(by_url(c, "url"), m, material_for(c), c);
    else if (n == "instance_light")
      add_light(by_url(c, "url"), m, c);
    else if (n == "instance_camera")
      add_camera(by_url(c, "url"), m, c);
    else if (n == "node")
      enter(c, m, c);
    else if (n == "instance_node") {
      const pugi::xml_node target = by_url(c, "url");
      for (const Frame& g : stack)
        if (g.node == target) fail(c, "instance_node refers to a node that contains it (a cycle)");
      enter(target, m, c);
    }
  }
}

Scene DaeParser::parse() {
  pugi::xml_document doc;
  auto res = doc.load_buffer(text_.data(), text_.size(), pugi::parse_default);
  if (!res) {
    auto it = std::upper_bound(line_starts_.begin(), line_starts_.end(), size_t(std::max<ptrdiff_t>(0, res.offset)));
    // pugixml reports the end of input one past the last line; the message names a line the file has.
    const int lines = int(line_starts_.size()) - (!text_.empty() && text_.back() == '\n' ? 1 : 0);
    throw InputError(FileLoc{name_, std::max(1, std::min(int(it - line_starts_.begin()), lines)), ""},
                     std::string("not valid XML: ") + res.description());
  }
  auto root = doc.child("COLLADA");
  if (!root) throw InputError(FileLoc{name_, 0, ""}, "not a COLLADA file (no <COLLADA> root element)");
  scene_.source = name_;
  scene_.is_cs184 = true;
  std::string up = root.child("asset").child_value("up_axis");
  if (up == "X_UP")
    up_axis_ = 0;
  else if (up == "Y_UP")
    up_axis_ = 1;
  else if (up == "Z_UP" || up.empty())
    up_axis_ = up.empty() ? 1 : 2;
  else
    fail(root.child("asset").child("up_axis"), "unknown up_axis '" + up + "'");
  index_ids(root);
  auto ivs = root.child("scene").child("instance_visual_scene");
  if (!ivs)
    throw InputError(FileLoc{name_, line_of(root), "<COLLADA>"}, "no <scene>/<instance_visual_scene>: the file has no scene to render");
  auto vs = by_url(ivs, "url");
  visit(vs, up_axis_matrix());
  if (scene_.primitive_count() == 0) throw InputError(FileLoc{name_, line_of(vs), "<visual_scene>"}, "the scene has no geometry");
  return std::move(scene_);
}

}  // namespace

Scene load_dae_from_memory(const std::string& text, const std::string& name) {
  DaeParser p(text, name);
  Scene s = p.parse();
  s.finalize();
  return s;
}

Scene load_dae(const std::string& path) { return load_dae_from_memory(read_file_bytes(path), path); }

}  // namespace pt

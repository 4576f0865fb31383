#include "render/lights.hpp"

#include "render/sampling.hpp"

#include <algorithm>

namespace pt {

LightSet LightSet::build(const Scene& scene, int light_samples, PointFalloff falloff, const EnvironmentMap* env, bool one_sided_emitters) {
  LightSet ls;
  const int ns = std::max(1, light_samples);
  float acc = 0.f;
  std::vector<float> mesh_cdf{0.f};  // running power
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& L = scene.lights[i];
    if (L.kind == LightKind::Triangle) {
      const bool two = scene.materials[scene.tris.material[L.triangle]].emission_two_sided && !one_sided_emitters;
      float power = (two ? 2.f : 1.f) * L.area * std::max(luminance(L.radiance), 1e-12f);
      ls.mesh_two_sided.push_back(two ? 1 : 0);
      acc += power;
      ls.mesh_tris.push_back(L.triangle);
      mesh_cdf.push_back(acc);
      ls.mesh_radiance.push_back(L.radiance);
      continue;
    }
    const uint32_t idx = uint32_t(ls.lights.size());
    ls.lights.push_back(L);
    if (L.kind == LightKind::Point && falloff != PointFalloff::File)
      ls.lights.back().attenuation = falloff == PointFalloff::None ? Vec3(1.f, 0.f, 0.f) : Vec3(0.f, 0.f, 1.f);
    bool is_delta = L.kind == LightKind::Point || L.kind == LightKind::Directional;
    ls.units.push_back(LightUnit{LightUnit::Kind::list, idx, is_delta ? 1 : ns});
    if (L.kind == LightKind::Area) ls.area_rects.push_back(int(idx));
    if (L.kind == LightKind::Ambient) {
      ls.has_ambient = true;
      ls.ambient += L.radiance;
    }
  }
  ls.samples_per_light = ns;
  ls.tri_light.assign(scene.tris.size(), -1);
  for (size_t k = 0; k < ls.mesh_tris.size(); ++k) ls.tri_light[ls.mesh_tris[k]] = int32_t(k);
  if (!ls.mesh_tris.empty()) {
    ls.mesh_power = acc;
    for (auto& c : mesh_cdf) c /= acc;
    mesh_cdf.back() = 1.f;
    ls.mesh_pick = GuidedCdf(std::move(mesh_cdf));
    ls.units.push_back(LightUnit{LightUnit::Kind::mesh, 0, ns});
  }
  if (env) {
    ls.env = env;
    ls.units.push_back(LightUnit{LightUnit::Kind::environment, 0, ns});
  }
  return ls;
}

float LightSet::mesh_light_pdf(uint32_t tri, float area, float t, float cos_l) const {
  if (tri >= tri_light.size() || tri_light[tri] < 0 || !(area > 0.f)) return 0.f;
  const size_t k = size_t(tri_light[tri]);
  if (mesh_two_sided[k]) cos_l = std::fabs(cos_l);
  if (!(cos_l > 0.f)) return 0.f;
  const float prob = mesh_pick.prob(k);
  return prob / area * t * t / cos_l;
}

bool LightSet::hit_area_light(const Ray& r, float tmax, float& t_out, Vec3& Le, float* pdf, const Vec3& n) const {
  bool hit = false;
  for (int idx : area_rects) {
    const Light& L = lights[size_t(idx)];
    float t, denom, su, sv;
    if (!area_light_hit(L, r, tmax, t, denom, su, sv)) continue;
    tmax = t;
    t_out = t;
    Le = L.radiance;
    if (pdf) {
      const float len = glm::length(r.d);
      float density = 1.f;  // over the parameter square
      if (product_area_sampling) {
        float w[4];
        area_light_weights(L, r.o, n, w);
        density = bilinear_pdf(std::clamp(su + 0.5f, 0.f, 1.f), std::clamp(sv + 0.5f, 0.f, 1.f), w);
      }
      *pdf = density * (t * len) * (t * len) / (L.area * (-denom / len));
    }
    hit = true;
  }
  return hit;
}

}  // namespace pt

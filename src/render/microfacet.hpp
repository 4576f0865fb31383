#pragma once
// The rough conductor of the course's `microfacet` material: Beckmann normal distribution,
// height-correlated Smith masking-shadowing, the exact Fresnel term of a conductor with a complex
// index per channel, and importance sampling of either the visible normals (default) or the
// normal distribution itself. All in the local frame of the shading normal (+z).
#include "core/batch_math.hpp"
#include "core/math.hpp"

#include <cmath>

namespace pt {

/// How a microfacet lobe picks its normals: the distribution of normals visible from wo (Heitz and
/// d'Eon 2014, "Importance Sampling Microfacet-Based BSDFs using the Distribution of Visible
/// Normals"), or D(m) cos(theta_m) (Walter et al. 2007, the course's).
enum class MicrofacetSampling { Visible, Normals };

/// Inverse error function, single precision (Giles 2010, "Approximating the erfinv function",
/// GPU Computing Gems Jade, the single-precision polynomials), both branches evaluated and one
/// selected, for x in (-1, 1).
PT_FORCEINLINE float erfinv(float x) {
  const float w = -batch_log((1.f - x) * (1.f + x));
  const float w1 = w - 2.5f;
  float p1 = 2.81022636e-08f;
  p1 = 3.43273939e-07f + p1 * w1;
  p1 = -3.5233877e-06f + p1 * w1;
  p1 = -4.39150654e-06f + p1 * w1;
  p1 = 0.00021858087f + p1 * w1;
  p1 = -0.00125372503f + p1 * w1;
  p1 = -0.00417768164f + p1 * w1;
  p1 = 0.246640727f + p1 * w1;
  p1 = 1.50140941f + p1 * w1;
  const float w2 = std::sqrt(w) - 3.f;
  float p2 = -0.000200214257f;
  p2 = 0.000100950558f + p2 * w2;
  p2 = 0.00134934322f + p2 * w2;
  p2 = -0.00367342844f + p2 * w2;
  p2 = 0.00573950773f + p2 * w2;
  p2 = -0.0076224613f + p2 * w2;
  p2 = 0.00943887047f + p2 * w2;
  p2 = 1.00167406f + p2 * w2;
  p2 = 2.83297682f + p2 * w2;
  return (w < 5.f ? p1 : p2) * x;
}

/// Beckmann distribution of normals m (local, unit) with roughness alpha:
/// D(m) = exp(-tan^2(theta_m) / alpha^2) / (pi alpha^2 cos^4(theta_m)) (Walter et al. 2007, eq. 25).
/// Branch-free (core/batch_math.hpp's exp), as are Lambda, G1, G2 and the lobe's f and pdf: the
/// shade stage's microfacet loops vectorize.
PT_FORCEINLINE float beckmann_d(const Vec3& m, float alpha) {
  const float c2 = m.z * m.z;
  const float tan2 = (1.f - c2) / c2, a2 = alpha * alpha;
  const float d = batch_exp(-tan2 / a2) / (kPi * a2 * c2 * c2);
  return m.z > 0.f ? d : 0.f;
}

/// Smith's Lambda for the Beckmann distribution (Heitz 2014, "Understanding the Masking-Shadowing
/// Function in Microfacet-Based BRDFs", JCGT 3(2), eq. 72): with a = 1 / (alpha tan(theta)),
/// Lambda = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)) = exp(-a^2) (1 / (2 a sqrt(pi)) - P(a) / 2),
/// erfc(a) = P(a) exp(-a^2) by Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
PT_FORCEINLINE float beckmann_lambda(const Vec3& w, float alpha) {
  const float c = std::fabs(w.z), s2 = 1.f - c * c;
  const float a = c / (alpha * std::sqrt(s2 > 0.f ? s2 : 0.f));  // inf at normal incidence
  const float t = 1.f / (1.f + 0.3275911f * a);
  const float p = t * (0.254829592f + t * (-0.284496736f + t * (1.421413741f + t * (-1.453152027f + t * 1.061405429f))));
  const float l = batch_exp(-a * a) * (0.28209479177387814f / a - 0.5f * p);  // 1 / (2 sqrt(pi))
  return (s2 > 0.f) & (a <= 8.f) & (l > 0.f) ? l : 0.f;                       // a > 8: below float resolution
}

PT_FORCEINLINE float smith_g1(const Vec3& w, float alpha) { return 1.f / (1.f + beckmann_lambda(w, alpha)); }
/// Height-correlated masking-shadowing G2 (Heitz 2014, eq. 99).
PT_FORCEINLINE float smith_g2(const Vec3& wo, const Vec3& wi, float alpha) {
  return 1.f / (1.f + beckmann_lambda(wo, alpha) + beckmann_lambda(wi, alpha));
}

/// Unpolarized Fresnel reflectance from air onto a conductor of complex index eta + i k, at
/// cos_i = cos of the angle to the normal: the exact formula in real arithmetic (pbrt-v3, sec.
/// 8.2.1, FrConductor), branch-free; std::complex's division and sqrt were libgcc/libm calls that
/// took a tenth of a microfacet scene's render.
PT_FORCEINLINE float fresnel_conductor(float cos_i, float eta, float k) {
  cos_i = cos_i < 0.f ? 0.f : (cos_i > 1.f ? 1.f : cos_i);
  const float cos2 = cos_i * cos_i, sin2 = 1.f - cos2;
  const float eta2 = eta * eta, k2 = k * k;
  const float t0 = eta2 - k2 - sin2;
  const float a2b2 = std::sqrt(t0 * t0 + 4.f * eta2 * k2);
  const float t1 = a2b2 + cos2;
  const float a = std::sqrt(0.5f * (a2b2 + t0) > 0.f ? 0.5f * (a2b2 + t0) : 0.f);
  const float t2 = 2.f * cos_i * a;
  const float rs = (t1 - t2) / (t1 + t2);
  const float t3 = cos2 * a2b2 + sin2 * sin2;
  const float t4 = t2 * sin2;
  const float rp = rs * (t3 - t4) / (t3 + t4);
  return 0.5f * (rp + rs);
}
PT_FORCEINLINE Vec3 fresnel_conductor(float cos_i, const Vec3& eta, const Vec3& k) {
  return {fresnel_conductor(cos_i, eta.x, k.x), fresnel_conductor(cos_i, eta.y, k.y), fresnel_conductor(cos_i, eta.z, k.z)};
}

struct MicrofacetLobe {
  float alpha = 0.5f;
  Vec3 eta{1.f}, k{0.f};
  MicrofacetSampling sampling = MicrofacetSampling::Visible;

  /// f(wo, wi) = F(wo.h) D(h) G2 / (4 cos_o cos_i), reflection only (local directions).
  PT_FORCEINLINE Vec3 f(const Vec3& wo, const Vec3& wi) const {
    const Vec3 h = half_vector(wo, wi);
    const float dg = beckmann_d(h, alpha) * smith_g2(wo, wi, alpha) / (4.f * wo.z * wi.z);
    const bool valid = (wo.z > 0.f) & (wi.z > 0.f) & (h.z > 0.f);
    // The components one by one: g++ gathers floats of the lobes, not their Vec3s.
    const float c = glm::dot(wo, h);
    const Vec3 F(fresnel_conductor(c, eta.x, k.x), fresnel_conductor(c, eta.y, k.y), fresnel_conductor(c, eta.z, k.z));
    return select3(valid, F * dg, Vec3(0.f));
  }

  /// Solid-angle density with which sample() draws wi from wo.
  PT_FORCEINLINE float pdf(const Vec3& wo, const Vec3& wi) const {
    const Vec3 h = half_vector(wo, wi);
    const float woh = glm::dot(wo, h);
    const float p = normal_pdf(wo, h) / (4.f * woh);  // the reflection Jacobian d(h)/d(wi) = 1 / (4 wo.h)
    return (wo.z > 0.f) & (wi.z > 0.f) & (h.z > 0.f) & (woh > 0.f) ? p : 0.f;
  }

  /// Density of the normal m drawn from wo (before reflection).
  PT_FORCEINLINE float normal_pdf(const Vec3& wo, const Vec3& m) const {
    const float d = beckmann_d(m, alpha);
    // D_wo(m) = G1(wo) max(0, wo.m) D(m) / cos_o (Heitz and d'Eon 2014, eq. 2).
    const float wom = glm::dot(wo, m);
    const float visible = smith_g1(wo, alpha) * (wom > 0.f ? wom : 0.f) * d / wo.z;
    return sampling == MicrofacetSampling::Normals ? d * m.z : visible;
  }

  /// A normal from wo (cos_o > 0) for the uniform pair (u1, u2).
  Vec3 sample_normal(const Vec3& wo, float u1, float u2) const {
    if (sampling == MicrofacetSampling::Normals) return walter_normal(u1, u2);
    const Vec3 ws = stretched(wo);
    float sx, sy;
    visible_slopes(1, &ws.z, &u1, &u2, &sx, &sy);
    return visible_normal(ws, sx, sy);
  }

  /// Sampled direction wi and its weight f cos_i / pdf; false when the pair gives no direction.
  /// The shade stage takes a batch's normals lanes at a time (visible_slopes) and finishes each
  /// with from_normal.
  bool sample(const Vec3& wo, float u1, float u2, Vec3& wi, Vec3& weight, float& pdf_out) const {
    return from_normal(wo, sample_normal(wo, u1, u2), wi, weight, pdf_out);
  }

  /// Normals mode: tan^2(theta_m) = -alpha^2 log(1 - u1), phi = 2 pi u2 (Walter et al. 2007, eqs.
  /// 28, 29).
  PT_FORCEINLINE Vec3 walter_normal(float u1, float u2) const {
    const float tan2 = -alpha * alpha * batch_log(1.f - u1);
    const float c = 1.f / std::sqrt(1.f + tan2), s2 = 1.f - c * c, s = std::sqrt(s2 > 0.f ? s2 : 0.f);
    float sp, cp;
    sincos_2pi(u2, sp, cp);
    return {s * cp, s * sp, c};
  }
  /// Visible mode: wo stretched to the alpha = 1 configuration, where visible_slopes samples...
  PT_FORCEINLINE Vec3 stretched(const Vec3& wo) const { return glm::normalize(Vec3(alpha * wo.x, alpha * wo.y, wo.z)); }
  /// ... the slopes (sx, sy), rotated to ws's azimuth and unstretched into a normal.
  PT_FORCEINLINE Vec3 visible_normal(const Vec3& ws, float sx, float sy) const {
    const float r = std::sqrt(ws.x * ws.x + ws.y * ws.y);
    const float cp = r > 0.f ? ws.x / r : 1.f, sp = r > 0.f ? ws.y / r : 0.f;
    const float tx = cp * sx - sp * sy, ty = sp * sx + cp * sy;
    return glm::normalize(Vec3(-alpha * tx, -alpha * ty, 1.f));
  }

  /// The sample of normal m from wo: wi its reflection, the weight f cos_i / pdf and the pdf;
  /// false where wo, m or wi is below the surface. Branch-free.
  PT_FORCEINLINE bool from_normal(const Vec3& wo, const Vec3& m, Vec3& wi, Vec3& weight, float& pdf_out) const {
    const float wom = glm::dot(wo, m);
    wi = 2.f * wom * m - wo;
    const Vec3 F(fresnel_conductor(wom, eta.x, k.x), fresnel_conductor(wom, eta.y, k.y), fresnel_conductor(wom, eta.z, k.z));
    pdf_out = normal_pdf(wo, m) / (4.f * wom);
    const float g2 = smith_g2(wo, wi, alpha);
    // Visible: f cos_i / pdf = F G2 / G1(wo), D and the cosines cancelling (Heitz and d'Eon 2014,
    // eq. 18). Normals: F D G2 / (4 cos_o cos_i) cos_i / (D cos_m / (4 wo.m)) = F G2 wo.m / (cos_o cos_m).
    weight = F * (sampling == MicrofacetSampling::Visible ? g2 / smith_g1(wo, alpha) : g2 * wom / (wo.z * m.z));
    return (wo.z > 0.f) & (wom > 0.f) & (m.z > 0.f) & (wi.z > 0.f) & (pdf_out > 0.f) & (pdf_out < kInf);
  }

  /// NaN where wi = -wo, which f's and pdf's tests (wo.z > 0, wi.z > 0) refuse anyway. (A select
  /// of a default there made g++ fold the later h.z > 0 into a select of booleans it does not
  /// vectorize.)
  PT_FORCEINLINE static Vec3 half_vector(const Vec3& wo, const Vec3& wi) {
    const Vec3 h = wo + wi;
    return h / std::sqrt(glm::dot(h, h));
  }

  /// Lanes visible_slopes takes at once.
  static constexpr size_t kLanes = 16;
  /// Slopes of a visible normal of the alpha = 1 Beckmann surface seen at cos_theta, with the
  /// view in the xz-plane, for lanes [0, m) (m <= kLanes): x by inverting its marginal CDF, y
  /// from its Gaussian. The x CDF in b = erf(x) is
  /// C(b) = (1 + b + tan(theta) exp(-erfinv(b)^2) / sqrt(pi)) / norm on b in [-1, erf(cot(theta))],
  /// inverted by Newton steps kept inside a bisection bracket (Jakob 2014, "An Improved Visible
  /// Normal Sampling Routine for the Beckmann Distribution", with its initial guess). Every lane
  /// steps together, branch-free, until all have converged (at most 20 steps); a converged lane
  /// keeps its value.
  static void visible_slopes(size_t m, const float* cos_theta, const float* u1, const float* u2, float* sx, float* sy) {
    constexpr float inv_sqrt_pi = 0.56418958354775628f;
    float U1[kLanes], tan_t[kLanes], norm[kLanes], lo[kLanes], hi[kLanes], b[kLanes];
    uint32_t flat[kLanes], done[kLanes];  // (32-bit flags: g++ mixes no 8-bit lanes with floats)
    for (size_t l = 0; l < m; ++l) {
      const float v1 = u1[l] < 1e-6f ? 1e-6f : (u1[l] > 1.f - 1e-6f ? 1.f - 1e-6f : u1[l]);
      const float v2 = u2[l] < 1e-6f ? 1e-6f : (u2[l] > 1.f - 1e-6f ? 1.f - 1e-6f : u2[l]);
      sy[l] = erfinv(2.f * v2 - 1.f);
      const float c = cos_theta[l], s2 = 1.f - c * c, sin_t = std::sqrt(s2 > 0.f ? s2 : 0.f);
      const float tan_theta = sin_t / c, cot_theta = c / sin_t;
      const float maxval = batch_erf(cot_theta);
      const float theta = batch_acos(c < 1.f ? c : 1.f);
      const float fit = 1.f + theta * (-0.876f + theta * (0.4265f - 0.0594f * theta));
      U1[l] = v1;
      tan_t[l] = tan_theta;
      norm[l] = 1.f / (1.f + maxval + inv_sqrt_pi * tan_theta * batch_exp(-cot_theta * cot_theta));
      lo[l] = -1.f;
      hi[l] = maxval;
      b[l] = maxval - (1.f + maxval) * batch_exp(fit * batch_log(1.f - v1));  // maxval - (1 + maxval) (1 - u1)^fit
      // Normal incidence: the slopes are the plain Gaussian. (A view below the horizon, which the
      // sample refuses, steps no further either.)
      flat[l] = uint32_t(!(c <= 0.99999f));
      done[l] = uint32_t(!(c <= 0.99999f) | !(c > 0.f));
    }
    for (int it = 0; it < 20; ++it) {
      uint32_t open = 0;
      for (size_t l = 0; l < m; ++l) {
        const float bl = (b[l] >= lo[l]) & (b[l] <= hi[l]) ? b[l] : 0.5f * (lo[l] + hi[l]);  // also catches NaN
        const float x = erfinv(bl);
        const float value = norm[l] * (1.f + bl + inv_sqrt_pi * tan_t[l] * batch_exp(-x * x)) - U1[l];
        const bool stop = done[l] | (std::fabs(value) < 1e-6f);
        hi[l] = !stop & (value > 0.f) ? bl : hi[l];
        lo[l] = !stop & !(value > 0.f) ? bl : lo[l];
        const float step = value / (norm[l] * (1.f - x * tan_t[l]));
        b[l] = done[l] ? b[l] : (stop ? bl : bl - step);
        done[l] = uint32_t(stop);
        open |= uint32_t(!stop);
      }
      if (!open) break;
    }
    for (size_t l = 0; l < m; ++l) {
      const float bc = b[l] < -1.f + 1e-7f ? -1.f + 1e-7f : (b[l] > 1.f - 1e-7f ? 1.f - 1e-7f : b[l]);
      sx[l] = erfinv(flat[l] ? 2.f * U1[l] - 1.f : bc);
    }
  }
};

}  // namespace pt

#pragma once
// The error bounds of lightcuts (Walter et al. 2005; ALGORITHMS.md §3.2) and the unshadowed
// geometry term they bound, written once over a lane type so that the same arithmetic serves
// one cluster at one point (float), both children of a tree record at one point (Lanes), and
// one cluster at the points of a pixel tile (PixelLanes).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <glm/glm.hpp>
#include <immintrin.h>

#include "nodes/light/light_tree.h"
#include "nodes/light/vpl.h"

namespace r2m::light {

// The squared distance below which geometry terms are clamped (never 0, so no division by it).
inline float clamp_distance_squared(float min_distance) {
  return std::max(min_distance * min_distance, std::numeric_limits<float>::min());
}


// cos θ_x · G for one emitter, without visibility; 0 when the light is behind either surface.
inline float unshadowed_geometry(const glm::vec3& position, const glm::vec3& normal,
                                 const EmitterGeometry& emitter, float min_distance_squared) {
  const glm::vec3 to_light = emitter.position - position;
  const float distance_squared = glm::dot(to_light, to_light);
  if (!(distance_squared > std::numeric_limits<float>::min())) return 0.0f;
  const float inverse_distance = 1.0f / std::sqrt(distance_squared);
  const float cos_at_point = glm::dot(normal, to_light) * inverse_distance;
  if (!(cos_at_point > 0.0f)) return 0.0f;
  float cos_at_light = 1.0f;
  if (emitter.kind == EmitterKind::oriented_cosine) {
    cos_at_light = -glm::dot(emitter.normal, to_light) * inverse_distance;
    if (!(cos_at_light > 0.0f)) return 0.0f;
  }
  return cos_at_point * cos_at_light / std::max(distance_squared, min_distance_squared);
}

// The bounds below are written once over `Real`: a float for one cluster, or Lanes, a vector
// whose lane c is child c of a NodeChildren record (lanes 2 and 3 idle), so that refining a
// node bounds both children in one pass. Every multiply-add is spelled out (fused where the
// machine has FMA), so that the compiler has nothing left to contract and a lane gets the
// bits of the float path (a test checks it); branches are selects.
using Lanes = float __attribute__((vector_size(16)));
// The points of a pixel tile at once, one per lane of one vector register: sixteen where the
// machine has AVX-512, eight where it has AVX (shade::TileLightcut bounds one cluster for all
// of them, the cluster's data broadcast and the points in lanes).
#if defined(__AVX512F__)
inline constexpr int kPixelLanes = 16;
#else
inline constexpr int kPixelLanes = 8;
#endif
using PixelLanes = float __attribute__((vector_size(4 * kPixelLanes)));
using PixelLanesInt = std::int32_t __attribute__((vector_size(4 * kPixelLanes)));
inline float splat(float value, float) { return value; }
inline Lanes splat(float value, Lanes) { return Lanes{value, value, value, value}; }
// value - 0 is value for every float, -0 included (0 + -0 would be +0).
inline PixelLanes splat(float value, PixelLanes) { return value - PixelLanes{}; }
inline float square_root(float x) { return std::sqrt(x); }
inline Lanes square_root(Lanes x) { return reinterpret_cast<Lanes>(_mm_sqrt_ps(reinterpret_cast<__m128>(x))); }
inline PixelLanes square_root(PixelLanes x) {
#if defined(__AVX512F__)
  return reinterpret_cast<PixelLanes>(_mm512_sqrt_ps(reinterpret_cast<__m512>(x)));
#elif defined(__AVX__)
  return reinterpret_cast<PixelLanes>(_mm256_sqrt_ps(reinterpret_cast<__m256>(x)));
#else
  for (int i = 0; i < kPixelLanes; ++i) x[i] = std::sqrt(x[i]);
  return x;
#endif
}
inline float absolute(float x) { return std::fabs(x); }
inline Lanes absolute(Lanes x) {
  return reinterpret_cast<Lanes>(_mm_andnot_ps(_mm_set1_ps(-0.0f), reinterpret_cast<__m128>(x)));
}
inline PixelLanes absolute(PixelLanes x) {
  return reinterpret_cast<PixelLanes>(reinterpret_cast<PixelLanesInt>(x) & 0x7fffffff);
}
// An estimate of 1/sqrt(x) (the machine's approximation instruction: the same table for every
// lane width of one machine, so a lane gets the float path's bits).
inline float reciprocal_square_root(float x) {
#if defined(__AVX512F__)
  return _mm_cvtss_f32(_mm_rsqrt14_ss(_mm_setzero_ps(), _mm_set_ss(x)));
#else
  return _mm_cvtss_f32(_mm_rsqrt_ss(_mm_set_ss(x)));
#endif
}
inline Lanes reciprocal_square_root(Lanes x) {
#if defined(__AVX512F__) && defined(__AVX512VL__)
  return reinterpret_cast<Lanes>(_mm_rsqrt14_ps(reinterpret_cast<__m128>(x)));
#else
  return reinterpret_cast<Lanes>(_mm_rsqrt_ps(reinterpret_cast<__m128>(x)));
#endif
}
inline PixelLanes reciprocal_square_root(PixelLanes x) {
#if defined(__AVX512F__)
  return reinterpret_cast<PixelLanes>(_mm512_rsqrt14_ps(reinterpret_cast<__m512>(x)));
#elif defined(__AVX__)
  return reinterpret_cast<PixelLanes>(_mm256_rsqrt_ps(reinterpret_cast<__m256>(x)));
#else
  for (int i = 0; i < kPixelLanes; ++i) x[i] = _mm_cvtss_f32(_mm_rsqrt_ss(_mm_set_ss(x[i])));
  return x;
#endif
}
// a·b + c
inline float mul_add(float a, float b, float c) {
#ifdef __FMA__
  return std::fma(a, b, c);
#else
  const float product = a * b;
  return product + c;
#endif
}
inline Lanes mul_add(Lanes a, Lanes b, Lanes c) {
#ifdef __FMA__
  return reinterpret_cast<Lanes>(_mm_fmadd_ps(reinterpret_cast<__m128>(a), reinterpret_cast<__m128>(b),
                                              reinterpret_cast<__m128>(c)));
#else
  return a * b + c;
#endif
}
inline PixelLanes mul_add(PixelLanes a, PixelLanes b, PixelLanes c) {
#if defined(__AVX512F__)
  return reinterpret_cast<PixelLanes>(_mm512_fmadd_ps(reinterpret_cast<__m512>(a), reinterpret_cast<__m512>(b),
                                                      reinterpret_cast<__m512>(c)));
#elif defined(__FMA__)
  return reinterpret_cast<PixelLanes>(_mm256_fmadd_ps(reinterpret_cast<__m256>(a), reinterpret_cast<__m256>(b),
                                                      reinterpret_cast<__m256>(c)));
#else
  return a * b + c;
#endif
}
// sqrt(1 - c²) as every bound forms it.
inline float sine_of(float cosine) { return std::sqrt(std::max(0.0f, mul_add(-cosine, cosine, 1.0f))); }
// The two children's values of a pair field, in lanes 0 and 1.
inline Lanes pair(const float (&values)[2]) {
  return reinterpret_cast<Lanes>(_mm_castpd_ps(_mm_load_sd(reinterpret_cast<const double*>(values))));
}

template <class Real>
struct Vec3Of {
  Real x, y, z;
};
template <class Real>
Real dot(const Vec3Of<Real>& a, const Vec3Of<Real>& b) {
  return mul_add(a.z, b.z, mul_add(a.y, b.y, a.x * b.x));
}
// std::max and std::clamp, as selects.
template <class Real>
Real larger(Real a, Real b) {
  return a < b ? b : a;
}
template <class Real>
Real clamped(Real v, Real low, Real high) {
  return v < low ? low : (high < v ? high : v);
}

// Upper bound of cos(angle between the frame's axis and v) over every v in the box [lower,
// upper]: the box is re-bounded in the frame's coordinates (conservative), then the height
// and the radial distance are chosen independently at their most favourable values.
template <class Real>
[[gnu::always_inline]] inline Real max_cos_over_box(const Vec3Of<Real>& tangent, const Vec3Of<Real>& bitangent, const Vec3Of<Real>& axis,
                      const Vec3Of<Real>& lower, const Vec3Of<Real>& upper) {
  const Real half_weight = splat(0.5f, Real{}), zero = splat(0.0f, Real{}), one = splat(1.0f, Real{});
  const Vec3Of<Real> center{half_weight * (lower.x + upper.x), half_weight * (lower.y + upper.y),
                            half_weight * (lower.z + upper.z)};
  const Vec3Of<Real> half{half_weight * (upper.x - lower.x), half_weight * (upper.y - lower.y),
                          half_weight * (upper.z - lower.z)};
  const auto absolute3 = [](const Vec3Of<Real>& v) { return Vec3Of<Real>{absolute(v.x), absolute(v.y), absolute(v.z)}; };
  const Real cx = dot(tangent, center), ex = dot(absolute3(tangent), half);
  const Real cy = dot(bitangent, center), ey = dot(absolute3(bitangent), half);
  const Real z_max = dot(axis, center) + dot(absolute3(axis), half);
  const Real x_low = cx - ex, x_high = cx + ex, y_low = cy - ey, y_high = cy + ey;
  const Real x = x_low > zero ? x_low : (x_high < zero ? -x_high : zero);
  const Real y = y_low > zero ? y_low : (y_high < zero ? -y_high : zero);
  const Real radial_above = mul_add(x, x, y * y);
  const Real radial_below = larger(x_low * x_low, x_high * x_high) + larger(y_low * y_low, y_high * y_high);
  const Real radial_squared = z_max > zero ? radial_above : radial_below;
  const Real length_squared = mul_add(z_max, z_max, radial_squared);
  // z / length from an estimated reciprocal square root refined by one Newton step (about
  // 1e-7 off, where a square root and a division would cost several times as long), raised by
  // 2^-20 so that it stays an upper bound.
  const Real estimate = reciprocal_square_root(length_squared);
  const Real half_length_squared = splat(0.5f, Real{}) * length_squared;
  const Real refined = estimate * mul_add(-half_length_squared * estimate, estimate, splat(1.5f, Real{}));
  const Real cosine = clamped(mul_add(z_max * refined, splat(0x1.0p-20f, Real{}), z_max * refined), -one, one);
  return length_squared > zero ? cosine : one;
}

// cos θ_x · G of one emitter, without visibility (0 behind either surface), at points in Real
// lanes (the tile lightcuts' term; float for one point).
template <class Real>
[[gnu::always_inline]] inline Real point_geometry(const Vec3Of<Real>& position, const Vec3Of<Real>& normal,
                                                  const EmitterGeometry& emitter, Real min_distance_squared) {
  const Real zero = splat(0.0f, Real{}), one = splat(1.0f, Real{});
  const Vec3Of<Real> to_light{splat(emitter.position.x, Real{}) - position.x, splat(emitter.position.y, Real{}) - position.y,
                              splat(emitter.position.z, Real{}) - position.z};
  const Real distance_squared = dot(to_light, to_light);
  const Real inverse_distance = one / square_root(distance_squared);
  const Real cos_at_point = dot(normal, to_light) * inverse_distance;
  Real cos_at_light = one;
  if (emitter.kind == EmitterKind::oriented_cosine) {
    const Vec3Of<Real> emitter_normal{splat(emitter.normal.x, Real{}), splat(emitter.normal.y, Real{}),
                                      splat(emitter.normal.z, Real{})};
    cos_at_light = -dot(emitter_normal, to_light) * inverse_distance;
  }
  const Real geometry = cos_at_point * cos_at_light / larger(distance_squared, min_distance_squared);
  const Real minimum = splat(std::numeric_limits<float>::min(), Real{});
  return minimum < distance_squared ? (zero < cos_at_point ? (zero < cos_at_light ? geometry : zero) : zero) : zero;
}

// The bound data of a cluster: one node, or both children of a record.
template <class Real>
struct ClusterBounds {
  Vec3Of<Real> lower, upper, intensity, cone_tangent, cone_bitangent, cone_axis;
  Real cone_cos_half_angle, cone_sin_half_angle;
};

inline ClusterBounds<Lanes> children_bounds(const NodeChildren& record) {
  const auto vec = [](const float (&v)[3][2]) { return Vec3Of<Lanes>{pair(v[0]), pair(v[1]), pair(v[2])}; };
  return {vec(record.lower),     vec(record.upper),          vec(record.intensity), vec(record.cone_tangent),
          vec(record.cone_bitangent), vec(record.cone_axis), pair(record.cone_cos_half_angle),
          pair(record.cone_sin_half_angle)};
}

inline ClusterBounds<float> node_bounds(const LightTreeNode& node) {
  const auto vec = [](const glm::vec3& v) { return Vec3Of<float>{v.x, v.y, v.z}; };
  const Frame cone(node.cone_axis);
  return {vec(node.lower), vec(node.upper),     vec(node.intensity), vec(cone.tangent),
          vec(cone.bitangent), vec(cone.axis), node.cone_cos_half_angle, sine_of(node.cone_cos_half_angle)};
}

// Upper bound of max(0, cos θ_light) over every emitter of the cluster toward `position`:
// θ_light is at least the smallest angle between the cone axis and a direction from the box
// to the point, minus the cone's half-angle.
template <class Real>
[[gnu::always_inline]] inline Real max_cos_at_lights(const ClusterBounds<Real>& cluster, const Vec3Of<Real>& position) {
  const Real zero = splat(0.0f, Real{}), one = splat(1.0f, Real{});
  const Real cos_half_angle = cluster.cone_cos_half_angle;
  const Vec3Of<Real> from_upper{position.x - cluster.upper.x, position.y - cluster.upper.y,
                                position.z - cluster.upper.z};
  const Vec3Of<Real> from_lower{position.x - cluster.lower.x, position.y - cluster.lower.y,
                                position.z - cluster.lower.z};
  const Real cos_min_angle =
      max_cos_over_box(cluster.cone_tangent, cluster.cone_bitangent, cluster.cone_axis, from_upper, from_lower);
  const Real sin_min_angle = square_root(larger(zero, mul_add(-cos_min_angle, cos_min_angle, one)));
  const Real sin_half_angle = cluster.cone_sin_half_angle;
  const Real cosine = clamped(mul_add(cos_min_angle, cos_half_angle, sin_min_angle * sin_half_angle), zero, one);
  // Omni lights inside (cos_half_angle -1), or a direction inside the cone: no bound below 1.
  return cos_half_angle <= -one ? one : (cos_min_angle >= cos_half_angle ? one : cosine);
}

// The shading point's side of the bound, shared by every cluster bounded at that point: in
// Real lanes like the cluster (both splatted from one point when the lanes are clusters, or
// one point per lane when they are pixels).
template <class Real>
struct PointBounds {
  Vec3Of<Real> position, tangent, bitangent, axis;  // the normal's frame (axis = normal)
  Vec3Of<Real> weighted_albedo;                     // ρ/π times the luminance weights
  Real min_distance_squared;
};

// One point, as the scalar and two-cluster callers hold it.
struct BoundPoint {
  glm::vec3 position;
  Frame normal_frame;
  glm::vec3 weighted_albedo;  // ρ/π times the luminance weights
  float min_distance_squared;

  template <class Real>
  PointBounds<Real> splatted() const {
    const auto splat3 = [](const glm::vec3& v) {
      return Vec3Of<Real>{splat(v.x, Real{}), splat(v.y, Real{}), splat(v.z, Real{})};
    };
    return {splat3(position),        splat3(normal_frame.tangent), splat3(normal_frame.bitangent),
            splat3(normal_frame.axis), splat3(weighted_albedo),      splat(min_distance_squared, Real{})};
  }
};

// The luminance of the error upper bound M_ub·G_ub·V_ub·I_C (V_ub = 1) of a cluster:
// dot(weighted_albedo, I_C) is the luminance of ρ/π ⊙ I_C.
template <class Real>
[[gnu::always_inline]] inline Real error_bound(const ClusterBounds<Real>& cluster, const PointBounds<Real>& at) {
  const Real zero = splat(0.0f, Real{});
  const Vec3Of<Real>& position = at.position;
  const Real energy = dot(at.weighted_albedo, cluster.intensity);
  const Vec3Of<Real> to_lower{cluster.lower.x - position.x, cluster.lower.y - position.y, cluster.lower.z - position.z};
  const Vec3Of<Real> to_upper{cluster.upper.x - position.x, cluster.upper.y - position.y, cluster.upper.z - position.z};
  const Real cos_at_point = max_cos_over_box(at.tangent, at.bitangent, at.axis, to_lower, to_upper);
  const Vec3Of<Real> gap{larger(larger(to_lower.x, position.x - cluster.upper.x), zero),
                         larger(larger(to_lower.y, position.y - cluster.upper.y), zero),
                         larger(larger(to_lower.z, position.z - cluster.upper.z), zero)};
  const Real distance_squared = larger(dot(gap, gap), at.min_distance_squared);
  const Real bound = energy * cos_at_point * max_cos_at_lights(cluster, position) / distance_squared;
  return energy > zero ? (cos_at_point > zero ? bound : zero) : zero;
}

template <class Real>
[[gnu::always_inline]] inline Real error_bound(const ClusterBounds<Real>& cluster, const BoundPoint& at) {
  return error_bound(cluster, at.splatted<Real>());
}

// The bound of one node of the tree (its cone frame computed here).
inline float error_bound(const LightTreeNode& node, const glm::vec3& position, const Frame& normal_frame,
                         const glm::vec3& weighted_albedo, float min_distance_squared) {
  return error_bound(node_bounds(node), BoundPoint{position, normal_frame, weighted_albedo, min_distance_squared});
}

// The bounds of both children of a record, in lanes 0 and 1.
inline void children_error_bounds(const NodeChildren& record, const BoundPoint& at, float (&bounds)[2]) {
  const Lanes lanes = error_bound(children_bounds(record), at);
  bounds[0] = lanes[0];
  bounds[1] = lanes[1];
}

}  // namespace r2m::light

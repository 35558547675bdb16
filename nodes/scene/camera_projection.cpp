#include "nodes/scene/camera_projection.h"

#include <cmath>

#include <immintrin.h>

namespace r2m::scene {
namespace {

// One definition of the arithmetic behind CameraState's and CameraProjection's members, so
// that all of them give the same bits.
float tangent_of_half(float fov_y) { return std::tan(0.5f * fov_y); }
float aspect_of(int width, int height) { return static_cast<float>(width) / static_cast<float>(height); }

glm::vec3 direction_through(const CameraState& c, float tan_half, float aspect, float px, float py, int width,
                            int height) {
  const float x = (2.0f * px / static_cast<float>(width) - 1.0f) * tan_half * aspect;
  const float y = (1.0f - 2.0f * py / static_cast<float>(height)) * tan_half;
  return c.forward + x * c.right + y * c.up;
}

#if defined(__FMA__)
// The dot products fused as the compiler fuses a.x b.x + a.y b.y + a.z b.z where the CPU has
// FMA, written out so that the vector lanes below can repeat them exactly.
inline float dot_fused(const glm::vec3& a, const glm::vec3& b) {
  return std::fma(a.z, b.z, std::fma(a.y, b.y, a.x * b.x));
}
#else
inline float dot_fused(const glm::vec3& a, const glm::vec3& b) { return glm::dot(a, b); }
#endif

inline glm::vec2 image_point(const CameraState& c, float tan_half, float aspect, const glm::vec3& world, int width,
                             int height, float* depth) {
  const glm::vec3 d = world - c.position;
  const float z = dot_fused(d, c.forward);
  if (depth) *depth = z;
  const float depth_scale = z * tan_half;
  const float x = dot_fused(d, c.right) / (depth_scale * aspect);
  const float y = dot_fused(d, c.up) / depth_scale;
  return {0.5f * (x + 1.0f) * static_cast<float>(width), 0.5f * (1.0f - y) * static_cast<float>(height)};
}

}  // namespace

glm::vec3 CameraState::ray_direction(float px, float py, int width, int height) const {
  return direction_through(*this, tangent_of_half(fov_y), aspect_of(width, height), px, py, width, height);
}

glm::vec2 CameraState::project(const glm::vec3& world, int width, int height, float* depth) const {
  return image_point(*this, tangent_of_half(fov_y), aspect_of(width, height), world, width, height, depth);
}

CameraProjection::CameraProjection(const CameraState& camera, int width, int height)
    : camera_(camera), width_(width), height_(height), tan_half_(tangent_of_half(camera.fov_y)),
      aspect_(aspect_of(width, height)) {}

glm::vec3 CameraProjection::ray_direction(float px, float py) const {
  return direction_through(camera_, tan_half_, aspect_, px, py, width_, height_);
}

glm::vec2 CameraProjection::project(const glm::vec3& world, float* depth) const {
  return image_point(camera_, tan_half_, aspect_, world, width_, height_, depth);
}

void CameraProjection::project(std::size_t count, const float* x, const float* y, const float* z, float* image_x,
                               float* image_y, float* depth) const {
  std::size_t i = 0;
#if defined(__AVX2__) && defined(__FMA__)
  // image_point, eight points per instruction: the same operations in the same order, each
  // correctly rounded (the divisions too), so every lane has the bits of the scalar call.
  const CameraState& c = camera_;
  auto fused_dot = [](__m256 dx, __m256 dy, __m256 dz, const glm::vec3& axis) {
    return _mm256_fmadd_ps(dz, _mm256_set1_ps(axis.z),
                           _mm256_fmadd_ps(dy, _mm256_set1_ps(axis.y), _mm256_mul_ps(dx, _mm256_set1_ps(axis.x))));
  };
  const __m256 one = _mm256_set1_ps(1.0f), half = _mm256_set1_ps(0.5f);
  const __m256 tan_half = _mm256_set1_ps(tan_half_), aspect = _mm256_set1_ps(aspect_);
  const __m256 width = _mm256_set1_ps(static_cast<float>(width_)), height = _mm256_set1_ps(static_cast<float>(height_));
  for (; i + 8 <= count; i += 8) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(x + i), _mm256_set1_ps(c.position.x));
    const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(y + i), _mm256_set1_ps(c.position.y));
    const __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(z + i), _mm256_set1_ps(c.position.z));
    const __m256 view = fused_dot(dx, dy, dz, c.forward);
    _mm256_storeu_ps(depth + i, view);
    const __m256 depth_scale = _mm256_mul_ps(view, tan_half);
    const __m256 across = _mm256_div_ps(fused_dot(dx, dy, dz, c.right), _mm256_mul_ps(depth_scale, aspect));
    const __m256 up = _mm256_div_ps(fused_dot(dx, dy, dz, c.up), depth_scale);
    _mm256_storeu_ps(image_x + i, _mm256_mul_ps(_mm256_mul_ps(half, _mm256_add_ps(across, one)), width));
    _mm256_storeu_ps(image_y + i, _mm256_mul_ps(_mm256_mul_ps(half, _mm256_sub_ps(one, up)), height));
  }
#endif
  for (; i < count; ++i) {
    const glm::vec2 p = project(glm::vec3(x[i], y[i], z[i]), depth + i);
    image_x[i] = p.x;
    image_y[i] = p.y;
  }
}

}  // namespace r2m::scene

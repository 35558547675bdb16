#pragma once
// CameraState's projection and eye rays for one image size, with the per-camera terms (the
// field of view's tangent, the aspect) computed once instead of per call, and the projection of
// many points at once in vector lanes: for the loops over pixels (exact motion), with the same
// bits as CameraState::project point by point.
#include <cstddef>

#include <glm/glm.hpp>

#include "nodes/scene/scene.h"

namespace r2m::scene {

class CameraProjection {
 public:
  CameraProjection(const CameraState& camera, int width, int height);
  const CameraState& camera() const { return camera_; }
  glm::vec3 ray_direction(float px, float py) const;
  glm::vec2 project(const glm::vec3& world, float* view_depth) const;
  // project() of the `count` points (x[i], y[i], z[i]) into (image_x[i], image_y[i]) and
  // view_depth[i].
  void project(std::size_t count, const float* x, const float* y, const float* z, float* image_x, float* image_y,
               float* view_depth) const;

 private:
  CameraState camera_;
  int width_, height_;
  float tan_half_, aspect_;
};

}  // namespace r2m::scene

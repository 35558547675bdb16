#include "nodes/camera/gbuffer_motion.h"

#include <cmath>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace r2m::camera {

GBufferMotion::GBufferMotion(std::shared_ptr<const GBuffer> gbuffer, FrameClock clock, float depth_tolerance)
    : gbuffer_(std::move(gbuffer)), clock_(clock), depth_tolerance_(depth_tolerance) {
  if (!gbuffer_ || !gbuffer_->scene) throw std::invalid_argument("GBufferMotion needs a traced G-buffer");
}

MotionField GBufferMotion::toward(int reference_frame, const MotionSource* reference) const {
  MotionField field;
  toward(reference_frame, reference, field);
  return field;
}

void GBufferMotion::toward(int reference_frame, const MotionSource* reference, MotionField& field) const {
  const GBuffer& g = *gbuffer_;
  if (field.width != g.width || field.height != g.height) field = MotionField(g.width, g.height);
  field.frame = g.frame;
  field.reference_frame = reference_frame;
  fill_rows(reference_frame, reference, 1, field.dx.data(), field.dy.data(), field.valid.data());
}

void GBufferMotion::toward_rows(int reference_frame, int row_step, const MotionSource* reference,
                                SampledMotionField& field) const {
  const GBuffer& g = *gbuffer_;
  field.resize(g.width, g.height, row_step);
  field.frame = g.frame;
  field.reference_frame = reference_frame;
  fill_rows(reference_frame, reference, row_step, field.dx.data(), field.dy.data(), field.valid.data());
}

void GBufferMotion::fill_rows(int reference_frame, const MotionSource* reference, int row_step, float* out_dx,
                              float* out_dy, std::uint8_t* out_valid) const {
  const GBuffer& g = *gbuffer_;
  const int width = g.width, height = g.height;
  const int rows = (height + row_step - 1) / row_step;
  const std::vector<float>* reference_depth = reference ? &reference->view_depth() : nullptr;
  if (reference_depth && reference_depth->size() != g.pixel_count())
    throw std::invalid_argument("reference MotionSource has a different resolution");

  const scene::SceneState state = g.scene->state_at(clock_.time_of(reference_frame));
  // A steered camera is not in the scene: the reference frame's camera is the one its own
  // scene_source recorded. A frame not recorded (not started yet, or past the feed's history)
  // has no camera to project with; this frame's own camera then gives zero camera motion.
  const scene::CameraProjection camera(
      g.camera_feed ? g.camera_feed->recorded(reference_frame).value_or(g.camera) : state.camera, width, height);
  const scene::CameraProjection own_camera(g.camera, width, height);
  const glm::vec3 reference_position = camera.camera().position;
  const float tolerance = depth_tolerance_;
  // Per object, its transform into the reference frame, or null for a static object (its
  // mesh space is world space).
  std::vector<const glm::mat4*> transform_of(g.scene->objects.size(), nullptr);
  for (std::size_t object = 0; object < transform_of.size(); ++object)
    if (g.scene->objects[object].dynamic) transform_of[object] = &state.object_transforms[object];

  // Visible in the reference frame if the pixel it lands in saw a surface at (nearly) this
  // depth. Only that pixel: accepting any of its neighbours would pass the one-pixel rim of a
  // disoccluded strip as visible.
  auto visible_there = [&](glm::vec2 p, float depth) {
    const int x = std::clamp(static_cast<int>(p.x), 0, width - 1), y = std::clamp(static_cast<int>(p.y), 0, height - 1);
    const float seen = (*reference_depth)[static_cast<std::size_t>(y) * width + x];
    return std::abs(seen - depth) <= tolerance * depth;
  };

  tbb::parallel_for(tbb::blocked_range<int>(0, rows), [&](const tbb::blocked_range<int>& sampled) {
    for (int row = sampled.begin(); row != sampled.end(); ++row) {
      const int y = row * row_step;
      for (int x = 0; x < width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width + x;
        const std::size_t out = static_cast<std::size_t>(row) * width + x;
        const glm::vec2 here(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
        glm::vec2 there;
        float depth = 0.0f;
        bool valid;
        if (g.hit(i)) {
          const glm::mat4* transform = transform_of[g.object_id[i]];
          const glm::vec3 world =
              transform ? glm::vec3(*transform * glm::vec4(g.object_position[i], 1.0f)) : g.object_position[i];
          there = camera.project(world, &depth);
          valid = depth > 0.0f;
        } else {
          // A point at infinity along this pixel's ray: only the camera's rotation moves it.
          const glm::vec3 direction = own_camera.ray_direction(here.x, here.y);
          there = camera.project(reference_position + direction, &depth);
          valid = depth > 0.0f;
          depth = std::numeric_limits<float>::infinity();
        }
        valid = valid && there.x >= 0.0f && there.x < static_cast<float>(width) && there.y >= 0.0f &&
                there.y < static_cast<float>(height);
        if (valid && reference_depth) {
          if (std::isinf(depth)) {
            const int rx = static_cast<int>(there.x), ry = static_cast<int>(there.y);
            valid = std::isinf((*reference_depth)[static_cast<std::size_t>(ry) * width + rx]);
          } else {
            valid = visible_there(there, depth);
          }
        }
        if (valid) {
          out_dx[out] = there.x - here.x;
          out_dy[out] = there.y - here.y;
        } else {
          // Off-screen or hidden: the displacement is still exact where it exists (behind the
          // camera it does not), so keep it when finite for the encoder's candidate search.
          const bool finite = depth > 0.0f && std::isfinite(there.x) && std::isfinite(there.y);
          out_dx[out] = finite ? there.x - here.x : 0.0f;
          out_dy[out] = finite ? there.y - here.y : 0.0f;
        }
        out_valid[out] = valid ? 1 : 0;
      }
    }
  });
}

}  // namespace r2m::camera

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

glm::vec3 surface_point_at(const GBuffer& g, std::size_t pixel, const scene::SceneState& state) {
  const std::uint32_t index = g.object_id[pixel];
  const scene::Object& object = g.scene->objects[index];
  if (!object.dynamic) return g.object_position[pixel];
  glm::vec3 point = g.object_position[pixel];
  if (const scene::DeformedVertices* pose = state.pose(index)) {
    const glm::uvec3 corners = object.mesh.triangles[g.primitive_id[pixel]];
    const glm::vec2 b = g.barycentric[pixel];
    point = (1.0f - b.x - b.y) * pose->positions[corners.x] + b.x * pose->positions[corners.y] +
            b.y * pose->positions[corners.z];
  }
  return glm::vec3(state.object_transforms[index] * glm::vec4(point, 1.0f));
}

MotionField GBufferMotion::toward(int reference_frame, const MotionSource* reference) const {
  MotionField field;
  toward(reference_frame, reference, field);
  return field;
}

void GBufferMotion::toward(int reference_frame, const MotionSource* reference, MotionField& field) const {
  const GBuffer& g = *gbuffer_;
  const int width = g.width, height = g.height;
  if (field.width != width || field.height != height) field = MotionField(width, height);
  field.frame = g.frame;
  field.reference_frame = reference_frame;
  const std::vector<float>* reference_depth = reference ? &reference->view_depth() : nullptr;
  if (reference_depth && reference_depth->size() != g.pixel_count())
    throw std::invalid_argument("reference MotionSource has a different resolution");

  const scene::SceneState state = g.scene->state_at(clock_.time_of(reference_frame));
  // A steered camera is not in the scene: the reference frame's camera is the one its own
  // scene_source recorded. A frame not recorded (not started yet, or past the feed's history)
  // has no camera to project with; this frame's own camera then gives zero camera motion.
  const scene::CameraState camera =
      g.camera_feed ? g.camera_feed->recorded(reference_frame).value_or(g.camera) : state.camera;
  const float tolerance = depth_tolerance_;

  // Visible in the reference frame if the pixel it lands in saw a surface at (nearly) this
  // depth. Only that pixel: accepting any of its neighbours would pass the one-pixel rim of a
  // disoccluded strip as visible.
  auto visible_there = [&](glm::vec2 p, float depth) {
    const int x = std::clamp(static_cast<int>(p.x), 0, width - 1), y = std::clamp(static_cast<int>(p.y), 0, height - 1);
    const float seen = (*reference_depth)[static_cast<std::size_t>(y) * width + x];
    return std::abs(seen - depth) <= tolerance * depth;
  };

  tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y != rows.end(); ++y) {
      for (int x = 0; x < width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width + x;
        const glm::vec2 here(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f);
        glm::vec2 there;
        float depth = 0.0f;
        bool valid;
        if (g.hit(i)) {
          const glm::vec3 world = surface_point_at(g, i, state);
          there = camera.project(world, width, height, &depth);
          valid = depth > 0.0f;
        } else {
          // A point at infinity along this pixel's ray: only the camera's rotation moves it.
          const glm::vec3 direction = g.camera.ray_direction(here.x, here.y, width, height);
          there = camera.project(camera.position + direction, width, height, &depth);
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
          field.dx[i] = there.x - here.x;
          field.dy[i] = there.y - here.y;
        } else {
          // Off-screen or hidden: the displacement is still exact where it exists (behind the
          // camera it does not), so keep it when finite for the encoder's candidate search.
          const bool finite = depth > 0.0f && std::isfinite(there.x) && std::isfinite(there.y);
          field.dx[i] = finite ? there.x - here.x : 0.0f;
          field.dy[i] = finite ? there.y - here.y : 0.0f;
        }
        field.valid[i] = valid ? 1 : 0;
      }
    }
  });
}

}  // namespace r2m::camera

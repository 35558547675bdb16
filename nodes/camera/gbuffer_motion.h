#pragma once
// Exact motion from a G-buffer (ALGORITHMS.md §6): each pixel's visible point, kept in its
// object's own space, is re-transformed with the reference frame's object transform and
// projected with the reference frame's camera. A deforming object's point is the same
// barycentric point of the same triangle in the reference frame's pose. Background pixels (rays to infinity) move
// with the camera rotation only. Off-screen points, and points behind the reference camera,
// are invalid; when the reference frame's own MotionSource is given, points hidden there
// (their depth disagrees with what that frame saw in the pixel they land in)
// are invalid too.
#include <memory>

#include "nodes/camera/gbuffer.h"
#include "nodes/camera/motion_field.h"

namespace r2m::camera {

// Frame index to scene time, as the pipeline's clock maps it.
struct FrameClock {
  double fps = 30.0;
  double start_time = 0.0;
  double time_of(int frame) const { return start_time + static_cast<double>(frame) / fps; }
};

// Where the surface point seen in `pixel` (a hit) is in world space at `state`, another
// frame's scene state.
glm::vec3 surface_point_at(const GBuffer& g, std::size_t pixel, const scene::SceneState& state);

class GBufferMotion final : public MotionSource {
 public:
  // `depth_tolerance`: relative view-depth difference under which the reference frame's visible
  // surface counts as the same point.
  GBufferMotion(std::shared_ptr<const GBuffer> gbuffer, FrameClock clock, float depth_tolerance = 0.02f);

  int frame() const override { return gbuffer_->frame; }
  const std::vector<float>& view_depth() const override { return gbuffer_->view_depth; }
  MotionField toward(int reference_frame, const MotionSource* reference = nullptr) const override;

  // The same, into a caller's field (reused across frames: no allocation once sized).
  void toward(int reference_frame, const MotionSource* reference, MotionField& field) const;
  // Only the sampled rows' pixels are projected: a row step of 8 costs an eighth of toward().
  void toward_rows(int reference_frame, int row_step, const MotionSource* reference,
                   SampledMotionField& field) const override;
  const GBuffer& gbuffer() const { return *gbuffer_; }

 private:
  // Motion of image rows 0, row_step, 2 row_step, ... into consecutive rows of dx, dy and valid:
  // one computation behind the whole and the sampled field, so their values agree bit for bit.
  void fill_rows(int reference_frame, const MotionSource* reference, int row_step, float* dx, float* dy,
                 std::uint8_t* valid) const;

  std::shared_ptr<const GBuffer> gbuffer_;
  FrameClock clock_;
  float depth_tolerance_;
};

}  // namespace r2m::camera

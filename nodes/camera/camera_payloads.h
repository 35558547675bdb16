#pragma once
// Payload types of the camera stage: the G-buffer and the exact motion that eye_rays sends to
// the shading, reprojection and coding stages.
#include <type_traits>
#include <vector>

#include "graph/payload.h"
#include "nodes/camera/gbuffer.h"
#include "nodes/camera/motion_field.h"

namespace r2m::camera {
// Every per-pixel array, for the exchange of bands (graph/band.h); the framework fills the
// other processes' rows before anything downstream sees the G-buffer, hence the const_cast.
inline std::vector<graph::RowSpan> gbuffer_rows(const GBuffer& g) {
  std::vector<graph::RowSpan> spans;
  const auto add = [&](const auto& pixels) {
    using Pixel = typename std::decay_t<decltype(pixels)>::value_type;
    spans.push_back({reinterpret_cast<std::byte*>(const_cast<Pixel*>(pixels.data())),
                     sizeof(Pixel) * static_cast<std::size_t>(g.width), g.height});
  };
  add(g.position), add(g.object_position), add(g.shading_normal), add(g.geometric_normal), add(g.albedo);
  add(g.emission), add(g.view_depth), add(g.distance), add(g.object_id), add(g.primitive_id), add(g.barycentric);
  add(g.specular_bounces);
  return spans;
}
}  // namespace r2m::camera

R2M_PAYLOAD_TYPE_ROWS(r2m::camera::GBuffer, "gbuffer",
                      "per pixel: hit position, normals, albedo, emission, depth, object and primitive ids",
                      r2m::camera::gbuffer_rows)
R2M_PAYLOAD_TYPE(r2m::camera::MotionSource, "motion",
                 "exact screen-space motion of every pixel toward any other frame, on request")

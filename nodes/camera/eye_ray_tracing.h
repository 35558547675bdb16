#pragma once
// Eye rays into a G-buffer (ALGORITHMS.md §1 step 4): one task per 16x16 macroblock
// (tbb::parallel_for), rays traced as Embree packets (16, 8 or 4 wide), as a stream
// (rtcIntersect1M) or one by one. Every mode gives bit-identical G-buffers: each hit is
// re-intersected with its own triangle in object space, so t and the barycentrics do not
// depend on which Embree kernel found it.
#include <cstdint>

#include "graph/band.h"
#include "nodes/accel/accel.h"
#include "nodes/camera/gbuffer.h"

namespace r2m::camera {

enum class TraceMode { packet, stream, single };

struct EyeRayOptions {
  int width = 512;
  int height = 512;
  TraceMode mode = TraceMode::packet;
  int packet_width = 0;  // 16, 8 or 4; 0 = the widest the CPU runs natively
  graph::RowBand rows;   // only these rows are traced (a node rendering by band); default all
  // Specular events (mirrors, glass) an eye path follows before the diffuse shading takes over
  // (specular_chain.h); 0 shades every surface as its diffuse part.
  int specular_bounces = 8;
};

struct EyeRayStatistics {
  std::uint64_t rays = 0;
  std::uint64_t hits = 0;
  std::uint64_t specular_pixels = 0;  // seen through at least one mirror or glass surface
  int packet_width = 0;  // as used (0 for stream and single modes)
};

// Traces the camera of `state` into `gbuffer` (resized to the options' size; reuse it across
// frames and steady-state tracing allocates nothing). `state` is the frame's own scene state:
// an AccelState may be reused for several frames of a camera walkthrough (its geometry did not
// change), so the camera must come from the frame, not from accel.state().
EyeRayStatistics trace_eye_rays(const accel::AccelState& accel, const scene::SceneState& state,
                                const EyeRayOptions& options, int frame, GBuffer& gbuffer);
// The same with the camera of accel.state(), for callers that build one AccelState per frame.
EyeRayStatistics trace_eye_rays(const accel::AccelState& accel, const EyeRayOptions& options, int frame,
                                GBuffer& gbuffer);

// The packet width `requested` resolves to on this device (see EyeRayOptions::packet_width).
int resolve_packet_width(const accel::AccelState& accel, int requested);

}  // namespace r2m::camera

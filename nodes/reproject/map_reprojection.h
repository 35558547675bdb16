#pragma once
// Carrying a threshold map from one frame's pixel grid into the next along the renderer's
// exact motion: what the reproject node does, and what shading's frontier memory reuses for
// its own per-pixel state.
#include "nodes/camera/gbuffer.h"
#include "nodes/perceptual/perceptual_payloads.h"

namespace r2m::reproject {

struct ReprojectOptions {
  float depth_tolerance = 0.03f;   // relative
  float normal_similarity = 0.9f;  // cosine
};

// The map computed after `previous`'s frame, carried into `current`'s pixel grid (see
// reproject.cpp); pixels without a valid correspondence are marked invalid in `result`.
void reproject_map(const camera::GBuffer& current, const camera::GBuffer& previous,
                   const perceptual::ThresholdMap& previous_map, const ReprojectOptions& options,
                   perceptual::ThresholdMap& result);

}  // namespace r2m::reproject

#pragma once
// Where each pixel's lightcut ended in the previous frame (the frontier ratio τ / (k·ΔY) of
// shade::TileLightcut), carried along the renderer's exact motion into the next frame's grid,
// where it tells each pixel's cut search where to start. Only the search's speed depends on
// it, never an image: a pixel with no valid correspondence (or any pixel, under a band split
// that did not shade it) simply starts without a guess.
#include <memory>
#include <span>
#include <vector>

#include "nodes/camera/gbuffer.h"
#include "nodes/perceptual/perceptual_payloads.h"

namespace r2m::shade {

class FrontierMemory {
 public:
  // Per pixel of `current`, the previous frame's ratio at its corresponding point; 0 where none.
  std::vector<float> guesses_for(const camera::GBuffer& current) const;
  // Keeps this frame's ratios (0 where nothing was shaded) for the next frame.
  void remember(std::shared_ptr<const camera::GBuffer> gbuffer, std::vector<float> ratios);

 private:
  std::shared_ptr<const camera::GBuffer> gbuffer_;
  // The ratios in a threshold map's form: a float per pixel of one frame's grid, which is what
  // the reprojection carries.
  perceptual::ThresholdMap ratios_;
};

}  // namespace r2m::shade

#include "nodes/shade/frontier_memory.h"

#include "nodes/reproject/map_reprojection.h"

namespace r2m::shade {

std::vector<float> FrontierMemory::guesses_for(const camera::GBuffer& current) const {
  std::vector<float> guesses(current.pixel_count(), 0.0f);
  if (!gbuffer_ || gbuffer_->width != current.width || gbuffer_->height != current.height) return guesses;
  perceptual::ThresholdMap carried;
  reproject::reproject_map(current, *gbuffer_, ratios_, {}, carried);
  for (std::size_t i = 0; i < guesses.size() && i < carried.threshold.size(); ++i)
    if (carried.holds(i)) guesses[i] = carried.threshold[i];
  return guesses;
}

void FrontierMemory::remember(std::shared_ptr<const camera::GBuffer> gbuffer, std::vector<float> ratios) {
  ratios_.frame = gbuffer->frame;
  ratios_.width = gbuffer->width;
  ratios_.height = gbuffer->height;
  ratios_.threshold = std::move(ratios);
  ratios_.valid.clear();
  gbuffer_ = std::move(gbuffer);
}

}  // namespace r2m::shade

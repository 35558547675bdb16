#pragma once
// The payload the perceptual model and the renderer exchange: a per-pixel luminance-error
// threshold ΔY (ALGORITHMS.md §5), in the renderer's linear luminance units, in one frame's
// pixel grid. `dct_threshold` makes it from frame t; `reproject` carries it into frame t+1's
// grid (marking pixels without a correspondence); the lightcut stage stops refining where its
// error bound drops below it.
#include <cstdint>
#include <vector>

#include "graph/payload.h"

namespace r2m::perceptual {

struct ThresholdMap {
  int frame = 0;  // the frame whose pixel grid the values are in
  int width = 0;
  int height = 0;
  std::vector<float> threshold;     // ΔY per pixel, width * height, rows top to bottom
  std::vector<std::uint8_t> valid;  // empty: every value holds; else 0 where none does (use 2 % of Y)

  bool holds(std::size_t pixel) const { return valid.empty() || valid[pixel] != 0; }
};

}  // namespace r2m::perceptual

R2M_PAYLOAD_TYPE(r2m::perceptual::ThresholdMap, "threshold_map",
                 "per-pixel luminance-error threshold ΔY (linear) in one frame's grid, with validity")

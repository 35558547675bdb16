#pragma once
// Candidate motion vectors from the renderer's exact per-pixel motion: per macroblock the
// median, mean and dominant half-pel vector of the rows the encoder asks the renderer for.
#include <array>

#include "nodes/camera/motion_field.h"

namespace r2m::codec::encoder {

// Rows of the renderer's motion that summarise a macroblock: its rows 0 and 8. The renderer's
// vectors are smooth at that scale. Every other row gave the same candidates (bits to 0.01 %)
// as every row on the rendered Cornell box, Sponza and Sibenik sequences (codec_rendered_bench),
// every fourth and every eighth row the same BD-rate to 0.1 % (-19.8, -8.6 and -16.0 % against
// FFmpeg's EPZS at 300 frames); every eighth was 3-4 % faster in the whole encoder than every
// fourth. Only these rows are asked of the renderer, which computes no others.
constexpr int kMotionRowStep = 8;

struct MotionVector {
  int x = 0;  // half-pel units
  int y = 0;
  bool operator==(const MotionVector&) const = default;
};

// The distinct vectors tried for one macroblock and reference, in the order they were added.
struct CandidateList {
  std::array<MotionVector, 8> vectors;
  int count = 0;
  void add(const MotionVector& v) {
    for (int i = 0; i < count; ++i)
      if (vectors[i] == v) return;
    if (count < static_cast<int>(vectors.size())) vectors[count++] = v;
  }
};

// Median, mean and dominant half-pel vector of the valid pixels of one macroblock.
struct FieldSummary {
  bool any = false;
  MotionVector median, mean, dominant;
};

// Of the field's rows (every kMotionRowStep-th) inside macroblock (mb_x, mb_y).
FieldSummary summarise_field(const camera::SampledMotionField& field, int mb_x, int mb_y);

}  // namespace r2m::codec::encoder

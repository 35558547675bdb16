// The picture coder's first phase: each macroblock's mode and motion vectors, chosen among
// candidates derived from the renderer's motion by SAD on the reference plus a rate term.
#include <algorithm>
#include <cstdlib>

#include "nodes/codec/macroblock_vlc.h"
#include "nodes/codec/motion_compensation.h"
#include "nodes/codec/picture_coder.h"

namespace r2m::codec::encoder {
namespace {

constexpr int kRefinementThreshold = 2 * 256;  // SAD: two code values per sample

// Smallest f_code whose range [-16 f, 16 f - 1] (half-pel, f = 2^(f_code-1)) holds `extent`.
int f_code_for(int most_negative, int most_positive) {
  for (int f_code = 1; f_code <= 9; ++f_code) {
    const int f = 1 << (f_code - 1);
    if (most_negative >= -16 * f && most_positive <= 16 * f - 1) return f_code;
  }
  return 9;
}

// Approximate bits of a vector coded against its predictor (Table B.10 plus sign and
// residual); exact f_code is only known once the picture's vectors are.
int component_bits(int delta) {
  if (delta == 0) return 1;
  const int magnitude = std::abs(delta);
  if (magnitude <= 16) return motion_code_bits()[magnitude];
  int residual = 0;
  while ((16 << residual) < magnitude) ++residual;
  return 11 + residual;
}
int vector_bits(const MotionVector& v, const MotionVector& predictor) {
  return component_bits(v.x - predictor.x) + component_bits(v.y - predictor.y);
}

}  // namespace

void PictureCoder::decide() {
  int forward_low = 0, forward_high = 0, backward_low = 0, backward_high = 0;
  int forward_low_y = 0, forward_high_y = 0, backward_low_y = 0, backward_high_y = 0;
  for (int mb_y = 0; mb_y < c_.macroblocks_y; ++mb_y)
    for (int mb_x = 0; mb_x < c_.macroblocks_x; ++mb_x) {
      MacroblockChoice& choice = choices_[index(mb_x, mb_y)];
      if (mb_x == 0) predictor_[0] = predictor_[1] = MotionVector{};  // slice start
      choice = decide_macroblock(mb_x, mb_y);
      // Track what the coder's motion vector predictors will be (§7.6.3.4).
      if (choice.mode == MacroblockMode::intra) predictor_[0] = predictor_[1] = MotionVector{};
      if (uses_forward(choice.mode)) predictor_[0] = choice.forward;
      if (uses_backward(choice.mode)) predictor_[1] = choice.backward;
      if (uses_forward(choice.mode)) {
        forward_low = std::min(forward_low, choice.forward.x);
        forward_high = std::max(forward_high, choice.forward.x);
        forward_low_y = std::min(forward_low_y, choice.forward.y);
        forward_high_y = std::max(forward_high_y, choice.forward.y);
      }
      if (uses_backward(choice.mode)) {
        backward_low = std::min(backward_low, choice.backward.x);
        backward_high = std::max(backward_high, choice.backward.x);
        backward_low_y = std::min(backward_low_y, choice.backward.y);
        backward_high_y = std::max(backward_high_y, choice.backward.y);
      }
    }
  forward_f_code_[0] = f_code_for(forward_low, forward_high);
  forward_f_code_[1] = f_code_for(forward_low_y, forward_high_y);
  backward_f_code_[0] = f_code_for(backward_low, backward_high);
  backward_f_code_[1] = f_code_for(backward_low_y, backward_high_y);
  if (c_.mpeg1) {
    // MPEG-1 has one f_code per direction for both components.
    forward_f_code_[0] = forward_f_code_[1] = std::max(forward_f_code_[0], forward_f_code_[1]);
  }
}

// Legal half-pel range keeping the 16x16 prediction inside the padded reference and
// within the level's f_code.
void PictureCoder::vector_bounds(int mb_x, int mb_y, MotionVector& low, MotionVector& high) const {
  const int range_x = 16 << (c_.max_f_code_horizontal - 1);
  const int range_y = 16 << (c_.max_f_code_vertical - 1);
  low.x = std::max(-2 * mb_x * 16, -range_x);
  high.x = std::min(2 * (c_.macroblocks_x * 16 - 16 - mb_x * 16), range_x - 1);
  low.y = std::max(-2 * mb_y * 16, -range_y);
  high.y = std::min(2 * (c_.macroblocks_y * 16 - 16 - mb_y * 16), range_y - 1);
}

int PictureCoder::luma_sad(const PaddedFrame& reference, int mb_x, int mb_y, const MotionVector& v) {
  const std::uint8_t* original = source_.y.at(mb_x * 16, mb_y * 16);
  const std::uint8_t* position = reference.y.at(mb_x * 16 + (v.x >> 1), mb_y * 16 + (v.y >> 1));
  return sad_prediction_16x16(original, source_.y.width, position, reference.y.width, v.x & 1, v.y & 1);
}

// Best vector toward one reference among the renderer-derived candidates.
MotionVector PictureCoder::best_vector(const PaddedFrame& reference, const camera::SampledMotionField* field, int mb_x, int mb_y,
                         bool backward, int& best_cost) {
  // One macroblock's bounds for all its candidates and probes.
  MotionVector low, high;
  vector_bounds(mb_x, mb_y, low, high);
  auto clamped = [&](const MotionVector& v) {
    return MotionVector{std::clamp(v.x, low.x, high.x), std::clamp(v.y, low.y, high.y)};
  };
  CandidateList candidates;
  if (field != nullptr) {
    const FieldSummary summary = summarise_field(*field, mb_x, mb_y);
    if (summary.any) {
      candidates.add(clamped(summary.dominant));
      candidates.add(clamped(summary.median));
      candidates.add(clamped(summary.mean));
    }
  }
  candidates.add({0, 0});
  auto neighbour = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= c_.macroblocks_x) return;
    const MacroblockChoice& other = choices_[index(x, y)];
    if (!backward && uses_forward(other.mode)) candidates.add(clamped(other.forward));
    if (backward && uses_backward(other.mode)) candidates.add(clamped(other.backward));
  };
  neighbour(mb_x - 1, mb_y);
  neighbour(mb_x, mb_y - 1);
  neighbour(mb_x + 1, mb_y - 1);
  const int evaluated = std::min(candidates.count, c_.settings->motion_candidates);
  const MotionVector& predictor = predictor_[backward ? 1 : 0];
  const int lambda = lambda_for(mb_x, mb_y);
  auto cost_of = [&](const MotionVector& v) { return luma_sad(reference, mb_x, mb_y, v) + lambda * vector_bits(v, predictor); };
  MotionVector best = candidates.vectors[0];
  best_cost = cost_of(best);
  for (int i = 1; i < evaluated; ++i) {
    const int cost = cost_of(candidates.vectors[i]);
    if (cost < best_cost) {
      best_cost = cost;
      best = candidates.vectors[i];
    }
  }
  // Renderer vectors are exact: a near-perfect match gains nothing from its neighbours.
  if (c_.settings->half_pel_refinement && best_cost > kRefinementThreshold) {
    // The four axis neighbours, then the diagonal between the better of each pair when both
    // axes improved: five probes instead of eight, nearly the same vectors.
    const MotionVector centre = best;
    const int centre_cost = best_cost;
    int step[2] = {0, 0};
    for (int axis = 0; axis < 2; ++axis) {
      int axis_best = centre_cost;
      for (int direction : {-1, 1}) {
        const MotionVector probe =
            clamped({centre.x + (axis == 0 ? direction : 0), centre.y + (axis == 1 ? direction : 0)});
        if (probe == centre) continue;
        const int cost = cost_of(probe);
        if (cost < axis_best) {
          axis_best = cost;
          step[axis] = direction;
        }
        if (cost < best_cost) {
          best_cost = cost;
          best = probe;
        }
      }
    }
    if (step[0] != 0 && step[1] != 0) {
      const MotionVector probe = clamped({centre.x + step[0], centre.y + step[1]});
      const int cost = cost_of(probe);
      if (cost < best_cost) {
        best_cost = cost;
        best = probe;
      }
    }
  }
  return best;
}

MacroblockChoice PictureCoder::decide_macroblock(int mb_x, int mb_y) {
  MacroblockChoice choice;
  if (type_ == 'I') return choice;
  if (repeat_) {
    choice.mode = forward_reference_ != nullptr ? MacroblockMode::forward : MacroblockMode::backward;
    return choice;  // zero vectors
  }
  int best_sad = 1 << 30;
  int forward_sad = 1 << 30, backward_sad = 1 << 30;
  if (forward_reference_ != nullptr) {
    choice.forward = best_vector(*forward_reference_, forward_field_, mb_x, mb_y, false, forward_sad);
    choice.mode = MacroblockMode::forward;
    best_sad = forward_sad;
  }
  if (backward_reference_ != nullptr) {
    choice.backward = best_vector(*backward_reference_, backward_field_, mb_x, mb_y, true, backward_sad);
    if (backward_sad < best_sad) {
      best_sad = backward_sad;
      choice.mode = MacroblockMode::backward;
    }
  }
  if (forward_reference_ != nullptr && backward_reference_ != nullptr) {
    const MotionVector& f = choice.forward;
    const MotionVector& b = choice.backward;
    const int bidirectional_sad = sad_bidirectional_16x16(
        source_.y.at(mb_x * 16, mb_y * 16), source_.y.width,
        forward_reference_->y.at(mb_x * 16 + (f.x >> 1), mb_y * 16 + (f.y >> 1)), forward_reference_->y.width, f.x & 1,
        f.y & 1, backward_reference_->y.at(mb_x * 16 + (b.x >> 1), mb_y * 16 + (b.y >> 1)),
        backward_reference_->y.width, b.x & 1, b.y & 1);
    const int cost = bidirectional_sad +
                     lambda_for(mb_x, mb_y) * (vector_bits(choice.forward, predictor_[0]) +
                                               vector_bits(choice.backward, predictor_[1]));
    if (cost < best_sad) {
      best_sad = cost;
      choice.mode = MacroblockMode::bidirectional;
    }
  }
  // The deviation is never negative: within the bias of the best prediction, intra cannot win.
  if (best_sad <= c_.settings->intra_bias) return choice;
  const int intra_cost = mean_absolute_deviation_16x16(source_.y.at(mb_x * 16, mb_y * 16), source_.y.width);
  if (intra_cost + c_.settings->intra_bias < best_sad) choice.mode = MacroblockMode::intra;
  return choice;
}

}  // namespace r2m::codec::encoder

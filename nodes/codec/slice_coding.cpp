// The picture coder's second phase: the slices, macroblock by macroblock (prediction,
// residual transform and rate-distortion quantisation, skip decisions, header and VLC), with
// the reconstruction the decoder will make alongside.
#include <algorithm>
#include <cstring>

#include <tbb/parallel_for.h>

#include <immintrin.h>

#include "nodes/codec/dct.h"
#include "nodes/codec/macroblock_vlc.h"
#include "nodes/codec/motion_compensation.h"
#include "nodes/codec/picture_coder.h"
#include "nodes/codec/rd_quantisation.h"

namespace r2m::codec::encoder {
namespace {

constexpr std::size_t kSliceBytesReserved = 4096;
// Bits a coded macroblock spends besides its coefficients when it could have been skipped
// instead: address increment, macroblock_type, coded_block_pattern (typical lengths).
constexpr int kCodedHeaderBits = 8;
constexpr int kTransformSkipActivity = 10;

// Block `block` of macroblock (mb_x, mb_y) (0..3 the luma blocks in raster order, 4 Cb, 5 Cr):
// its samples in `frame`, and its part of the macroblock's prediction ([0,256) luma 16x16,
// [256,320) Cb 8x8, [320,384) Cr 8x8).
struct BlockView {
  std::uint8_t* samples;
  int stride;
  const std::uint8_t* predicted;
  int predicted_stride;
};
BlockView block_view(const PaddedFrame& frame, int block, int mb_x, int mb_y, const std::uint8_t* prediction) {
  if (block < 4) {
    const int ox = (block & 1) * 8, oy = (block >> 1) * 8;
    return {frame.y.at(mb_x * 16 + ox, mb_y * 16 + oy), frame.y.width, prediction + oy * 16 + ox, 16};
  }
  const Plane& plane = block == 4 ? frame.cb : frame.cr;
  return {plane.at(mb_x * 8, mb_y * 8), plane.width, prediction + (block == 4 ? 256 : 320), 8};
}

}  // namespace

void PictureCoder::code_slices(BitWriter& out) {
  std::vector<SliceOutput> slices(static_cast<std::size_t>(c_.macroblocks_y));
  tbb::parallel_for(0, c_.macroblocks_y, [&](int mb_y) { code_slice(slices[mb_y], mb_y); });
  std::int64_t slice_bytes = 0;
  for (const SliceOutput& slice : slices) slice_bytes += slice.writer.bits_written() / 8 + 1;
  out.reserve_additional(static_cast<std::size_t>(slice_bytes));  // one allocation, not a doubling series
  for (SliceOutput& slice : slices) {
    out.append_bytes(slice.writer.take_bytes());
    qscale_sum_ += slice.qscale_sum;
    qscale_count_ += slice.qscale_count;
    counts_.intra_macroblocks += slice.counts.intra_macroblocks;
    counts_.forward_macroblocks += slice.counts.forward_macroblocks;
    counts_.backward_macroblocks += slice.counts.backward_macroblocks;
    counts_.bidirectional_macroblocks += slice.counts.bidirectional_macroblocks;
    counts_.skipped_macroblocks += slice.counts.skipped_macroblocks;
  }
}

void PictureCoder::predict_luma(const PaddedFrame& reference, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out) const {
  const std::uint8_t* position = reference.y.at(mb_x * 16 + (v.x >> 1), mb_y * 16 + (v.y >> 1));
  predict_block(position, reference.y.width, v.x & 1, v.y & 1, 16, 16, out, 16);
}

void PictureCoder::predict_chroma(const Plane& plane, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out) {
  // 4:2:0 chroma vectors are the luma ones halved toward zero (§7.6.3.7).
  const int cx = v.x / 2, cy = v.y / 2;
  const std::uint8_t* position = plane.at(mb_x * 8 + (cx >> 1), mb_y * 8 + (cy >> 1));
  predict_block(position, plane.width, cx & 1, cy & 1, 8, 8, out, 8);
}

// prediction: [0,256) luma 16x16, [256,320) cb 8x8, [320,384) cr 8x8.
void PictureCoder::predict_macroblock(const MacroblockChoice& choice, int mb_x, int mb_y, std::uint8_t* prediction) const {
  alignas(32) std::uint8_t other[384];
  bool first = true;
  auto from = [&](const PaddedFrame& reference, const MotionVector& v) {
    std::uint8_t* target = first ? prediction : other;
    predict_luma(reference, mb_x, mb_y, v, target);
    predict_chroma(reference.cb, mb_x, mb_y, v, target + 256);
    predict_chroma(reference.cr, mb_x, mb_y, v, target + 320);
    if (!first) average_into(prediction, 16, other, 16, 16, 24);
    first = false;
  };
  if (uses_forward(choice.mode)) from(*forward_reference_, choice.forward);
  if (uses_backward(choice.mode)) from(*backward_reference_, choice.backward);
}

void PictureCoder::code_slice(SliceOutput& slice, int mb_y) {
  BitWriter& out = slice.writer;
  // Most slices fit (Sibenik at qscale 8, 4.2 Mbit/s: 0.5 KB per 512-wide row on average),
  // so the buffer does not grow through a series of reallocations and copies.
  out.reserve_additional(kSliceBytesReserved);
  const int dc_reset = 1 << (c_.settings->intra_dc_precision_bits - 1);
  int dc_predictor[3] = {dc_reset, dc_reset, dc_reset};
  MotionVector predictor[2];
  int current_code = 0;
  int previous_coded_x = -1;
  bool have_previous = false;
  MacroblockChoice previous;

  alignas(32) std::uint8_t prediction[384];
  alignas(32) std::int16_t residual[64];
  alignas(32) float coefficients[64];
  alignas(32) std::int16_t levels[6][64];
  alignas(32) std::int16_t reconstructed[64];
  const CoefficientTable intra_table =
      c_.settings->intra_vlc_format && !c_.mpeg1 ? CoefficientTable::one : CoefficientTable::zero;

  for (int mb_x = 0; mb_x < c_.macroblocks_x; ++mb_x) {
    MacroblockChoice choice = choices_[index(mb_x, mb_y)];
    const int wanted_code = nearest_quantiser_scale_code(macroblock_qscale_[index(mb_x, mb_y)], c_.nonlinear);
    const int quantiser_scale = quantiser_scale_from_code(wanted_code, c_.nonlinear);
    const QuantiserSetup setup = make_setup(quantiser_scale);
    const bool intra = choice.mode == MacroblockMode::intra;
    const bool edge = mb_x == 0 || mb_x == c_.macroblocks_x - 1;
    if (mb_x == 0) {
      out.put_start_code(static_cast<std::uint8_t>(mb_y + 1));
      out.put(static_cast<std::uint32_t>(wanted_code), 5);
      out.put(0, 1);  // extra_bit_slice
      current_code = wanted_code;
    }

    // Residual coding.
    int pattern = 0;
    const float lambda = rd_lambda(type_, quantiser_scale);
    float residual_saved = 0;
    int residual_bits = 0;
    if (intra) {
      pattern = 63;
      for (int block = 0; block < 6; ++block) {
        if (block < 4) {
          const int bx = mb_x * 2 + (block & 1), by = mb_y * 2 + (block >> 1);
          if (source_dct_ != nullptr) {
            const std::size_t offset = (static_cast<std::size_t>(by) * (c_.macroblocks_x * 2) + bx) * 64;
            std::memcpy(coefficients, source_dct_->original.data() + offset, sizeof coefficients);
          } else {
            forward_dct(source_.y.at(bx * 8, by * 8), source_.y.width, coefficients);
          }
        } else {
          const Plane& plane = block == 4 ? source_.cb : source_.cr;
          forward_dct(plane.at(mb_x * 8, mb_y * 8), plane.width, coefficients);
        }
        quantise_intra(coefficients, *c_.intra_matrix, (*c_.intra_steps)[quantiser_scale], setup, levels[block]);
        // Intra levels are not trimmed: at the I-pictures' small lambda, with the intra
        // quantiser's rounding below the midpoint, trimming them changed the BD-rate by
        // 0.1 % at most on the rendered sequences, not worth the time.
        if (minimal_) std::fill(levels[block] + 1, levels[block] + 64, 0);
      }
    } else {
      predict_macroblock(choice, mb_x, mb_y, prediction);
      if (!minimal_) {
        // The tests on the sum of absolute residuals come first: most blocks of a
        // well-predicted macroblock stop there, before their residual is formed.
        int activities[6];
        block_activities(mb_x, mb_y, prediction, activities);
        for (int block = 0; block < 6; ++block) {
          const int activity = activities[block];
          // |F(u,v)| <= sum|r| / 4 for the orthonormal basis: below the smallest step
          // every level is zero, so the transform can be skipped exactly.
          const QuantiserSteps& steps = (*c_.non_intra_steps)[quantiser_scale];
          if (activity * 0.25f < steps.smallest_step * (1.0f - setup.non_intra_rounding)) continue;
          // Nor is a block of small residual worth its transform: below 10 qscale (sum of
          // absolute residuals) it is left to the prediction, as FFmpeg's mpeg2video does.
          // (15 qscale measured 3-8 % faster on the rendered sequences, BD-rate within
          // 0.4 %, but starved CBR at low qscale: BitrateScheduleIsFollowed.)
          if (activity < kTransformSkipActivity * quantiser_scale) continue;
          const BlockView view = block_view(source_, block, mb_x, mb_y, prediction);
          residual_8x8(view.samples, view.stride, view.predicted, view.predicted_stride, residual);
          // A coded block costs at least 4 bits (one coefficient, end_of_block) and can save
          // no more than its energy (Parseval): below 4 lambda it would be dropped anyway.
          if (static_cast<float>(residual_energy(residual)) < 4.0f * lambda) continue;
          forward_dct(residual, coefficients);
          if (!quantise_non_intra(coefficients, *c_.non_intra_matrix, steps, setup, levels[block])) continue;
          const BlockCost cost = trim_levels(coefficients, levels[block], *c_.non_intra_matrix, quantiser_scale, lambda, c_.mpeg1);
          // A block not worth its bits is left to the prediction.
          if (cost.distortion_saved < lambda * static_cast<float>(cost.bits)) continue;
          pattern |= 1 << (5 - block);
          residual_saved += cost.distortion_saved;
          residual_bits += cost.bits;
        }
      }
    }

    // Skipped macroblocks (§7.6.6): P: zero vector; B: the previous macroblock's prediction.
    bool may_skip = false;
    if (!intra && !edge) {
      if (type_ == 'P') may_skip = choice.forward == MotionVector{};
      if (type_ == 'B' && have_previous && previous.mode != MacroblockMode::intra) {
        may_skip = previous.mode == choice.mode && (!uses_forward(choice.mode) || previous.forward == choice.forward) &&
                   (!uses_backward(choice.mode) || previous.backward == choice.backward);
      }
    }
    // A residual that could be dropped to skip the macroblock must also pay for the
    // macroblock's header (address increment, type, coded_block_pattern).
    if (may_skip && pattern != 0 && residual_saved < lambda * static_cast<float>(residual_bits + kCodedHeaderBits))
      pattern = 0;
    const bool skip = may_skip && pattern == 0;

    reconstruct(choice, mb_x, mb_y, prediction, levels, pattern, setup, reconstructed);
    count(choice, skip, slice.counts);

    if (skip) {
      dc_predictor[0] = dc_predictor[1] = dc_predictor[2] = dc_reset;
      if (type_ == 'P') predictor[0] = predictor[1] = MotionVector{};
      continue;
    }

    const std::int64_t macroblock_begin = out.bits_written();
    // macroblock_address_increment (with escapes past 33).
    int increment = mb_x - previous_coded_x;
    while (increment > 33) {
      put_code(out, kMacroblockEscape);
      increment -= 33;
    }
    put_code(out, macroblock_address_increment_code(increment));
    previous_coded_x = mb_x;

    MacroblockTypeFlags flags;
    flags.intra = intra;
    flags.pattern = !intra && pattern != 0;
    flags.quant = (intra || pattern != 0) && wanted_code != current_code;
    if (type_ == 'P' && !intra) {
      // A zero vector with coded residual is the cheaper "No MC" type.
      flags.motion_forward = !(choice.forward == MotionVector{} && pattern != 0);
    } else if (type_ == 'B' && !intra) {
      flags.motion_forward = uses_forward(choice.mode);
      flags.motion_backward = uses_backward(choice.mode);
    }
    put_code(out, macroblock_type_code(type_, flags));
    if (flags.quant) {
      out.put(static_cast<std::uint32_t>(wanted_code), 5);
      current_code = wanted_code;
    }
    if (flags.motion_forward) put_vector(out, choice.forward, predictor[0], forward_f_code_);
    if (flags.motion_backward) put_vector(out, choice.backward, predictor[1], backward_f_code_);
    if (flags.pattern) put_code(out, coded_block_pattern_code(pattern));

    if (intra) {
      const CoefficientTable table = intra_table;
      for (int block = 0; block < 6; ++block) {
        const int component = block < 4 ? 0 : block - 3;
        put_intra_dc(out, levels[block][0] - dc_predictor[component], block < 4);
        dc_predictor[component] = levels[block][0];
        put_coefficients(out, levels[block], 1, table, false, c_.mpeg1);
      }
      predictor[0] = predictor[1] = MotionVector{};
    } else {
      for (int block = 0; block < 6; ++block)
        if (pattern & (1 << (5 - block))) put_coefficients(out, levels[block], 0, CoefficientTable::zero, true, c_.mpeg1);
      dc_predictor[0] = dc_predictor[1] = dc_predictor[2] = dc_reset;
      if (type_ == 'P' && !flags.motion_forward) predictor[0] = MotionVector{};
    }
    if (c_.mpeg1 && mb_x == c_.macroblocks_x - 1) keep_last_macroblock_visible(out, macroblock_begin);
    if (intra || pattern != 0) {
      slice.qscale_sum += quantiser_scale;
      ++slice.qscale_count;
    }
    previous = choice;
    have_previous = true;
  }
}

// A slice's last macroblock that starts inside a byte and ends in it (a predicted one with no
// residual takes 6 or 7 bits) is followed by nothing but the zero bits that align the next
// start code. JSMpeg, the decoder browsers get from r2m serve, tests for the end of a slice at
// the next whole byte: there it finds the start code and drops that macroblock, leaving
// whatever its buffer held (wrong until the next I-picture). MPEG-1's macroblock stuffing
// before it (11 bits, which every decoder skips) makes the macroblock reach the next byte.
void PictureCoder::keep_last_macroblock_visible(BitWriter& out, std::int64_t begin) {
  const int offset = static_cast<int>(begin & 7);
  const int length = static_cast<int>(out.bits_written() - begin);
  if (offset == 0 || offset + length > 8) return;
  const std::uint32_t macroblock = out.take_last_bits(length);
  put_code(out, kMacroblockStuffing);
  out.put(macroblock, length);
}

QuantiserSetup PictureCoder::make_setup(int quantiser_scale) const {
  QuantiserSetup setup;
  setup.standard = c_.mpeg1 ? VideoStandard::mpeg1 : VideoStandard::mpeg2;
  setup.quantiser_scale = quantiser_scale;
  setup.intra_dc_precision_bits = c_.settings->intra_dc_precision_bits;
  return setup;
}

// Sum of |original - prediction| of each of the macroblock's six blocks (residual_8x8's
// return value, without forming the residual): psadbw over a 16-sample luma row yields the
// left and the right block's row sums at once.
void PictureCoder::block_activities(int mb_x, int mb_y, const std::uint8_t* prediction, int (&activities)[6]) const {
  const std::uint8_t* luma = source_.y.at(mb_x * 16, mb_y * 16);
  const int stride = source_.y.width;
  for (int half = 0; half < 2; ++half) {
    __m128i sums = _mm_setzero_si128();
    for (int y = 8 * half; y < 8 * half + 8; ++y)
      sums = _mm_add_epi64(sums, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(luma + y * stride)),
                                              _mm_load_si128(reinterpret_cast<const __m128i*>(prediction + y * 16))));
    activities[2 * half] = _mm_cvtsi128_si32(sums);
    activities[2 * half + 1] = _mm_extract_epi16(sums, 4);
  }
  for (int component = 0; component < 2; ++component) {
    const Plane& plane = component == 0 ? source_.cb : source_.cr;
    const std::uint8_t* chroma = plane.at(mb_x * 8, mb_y * 8);
    const std::uint8_t* predicted = prediction + 256 + 64 * component;
    __m128i sums = _mm_setzero_si128();
    for (int y = 0; y < 8; y += 2) {
      // Two 8-sample rows per register.
      const __m128i original =
          _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(chroma + y * plane.width)),
                             _mm_loadl_epi64(reinterpret_cast<const __m128i*>(chroma + (y + 1) * plane.width)));
      sums = _mm_add_epi64(sums, _mm_sad_epu8(original, _mm_load_si128(reinterpret_cast<const __m128i*>(predicted + y * 8))));
    }
    activities[4 + component] = _mm_cvtsi128_si32(sums) + _mm_extract_epi16(sums, 4);
  }
}

void PictureCoder::reconstruct(const MacroblockChoice& choice, int mb_x, int mb_y, const std::uint8_t* prediction,
                 std::int16_t (&levels)[6][64], int pattern, const QuantiserSetup& setup, std::int16_t* work) {
  for (int block = 0; block < 6; ++block) {
    const BlockView view = block_view(*reconstruction_, block, mb_x, mb_y, prediction);
    std::uint8_t* target = view.samples;
    const int stride = view.stride;
    const std::uint8_t* predicted = view.predicted;
    const int predicted_stride = view.predicted_stride;
    if (choice.mode == MacroblockMode::intra) {
      dequantise_intra(levels[block], *c_.intra_matrix, setup, work);
      inverse_dct_put(work, target, stride);
      continue;
    }
    for (int y = 0; y < 8; ++y) std::memcpy(target + y * stride, predicted + y * predicted_stride, 8);
    if (pattern & (1 << (5 - block))) {
      dequantise_non_intra(levels[block], *c_.non_intra_matrix, setup, work);
      inverse_dct_add(work, target, stride);
    }
  }
}

void PictureCoder::count(const MacroblockChoice& choice, bool skip, EncoderStatistics& counts) {
  if (skip) ++counts.skipped_macroblocks;
  switch (choice.mode) {
    case MacroblockMode::intra: ++counts.intra_macroblocks; break;
    case MacroblockMode::forward: ++counts.forward_macroblocks; break;
    case MacroblockMode::backward: ++counts.backward_macroblocks; break;
    case MacroblockMode::bidirectional: ++counts.bidirectional_macroblocks; break;
  }
}

}  // namespace r2m::codec::encoder

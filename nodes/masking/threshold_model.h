#pragma once
// The perceptual error-threshold model of ALGORITHMS.md §5 (paper §5, Eq. 1-5): from the
// encoder's DCT of frame t, how much luminance error each pixel tolerates before the coded
// frame would look different. The shade stage uses the map to stop lightcuts early.
//
// Readings this implementation fixes where paper and ALGORITHMS.md leave room:
//
// * Units. q_ij is the encoder's intra matrix entry, qscale the MPEG quantiser_scale, and
//   the quantiser step of AC coefficient (i,j) is q_ij * qscale / 16 (MPEG-2 intra
//   dequantisation F = QF * W * quantiser_scale / 16). Eq. 1-2 work with q_ij alone (the
//   masked matrix m_ij does not depend on qscale); Eq. 3 multiplies by step = qscale / 16.
//   "min AC q" is the smallest AC entry of the encoder's matrix (16 for the default).
// * Eq. 3 always distorts and tests the *original* coefficients c: the block to be rendered
//   is the original one, and whether c vanishes is a property of c. The strategies differ
//   only in the coefficients the masking (Eq. 1-2, including the mean DC) is computed from.
// * DC. MPEG-2 never quantises the intra DC with qscale: its step is intra_dc_mult =
//   8 / 4 / 2 / 1 for intra_dc_precision 8..11 bits, and it never vanishes. The default
//   (DcQuantisation::intra_dc_step) therefore distorts DC by half its true step, elevated
//   by the same luminance masking as the AC terms: c^_00 = c_00 + 1/2 s dc_step (t_00 / q_00).
//   This is Eq. 3's AC rule written as c + 1/2 s (true step) (m / q), applied to DC.
//   DcQuantisation::as_ac takes Eq. 3 literally for DC too (q_00 from the matrix,
//   step = qscale/16, vanishing branch included), which is what the paper's formula says.
// * Eq. 4 compares distorted against *original* luminance, as the paper says, with both
//   sides obtained the same way: inverse DCT, then ToneCurve::luma_code_to_linear. The
//   original side is the inverse tone map of the undistorted block, not the renderer's Y,
//   so the 8-bit rounding of the luma, the display clip and the difference between luma and
//   true luminance cancel instead of entering the tolerance as spurious error (the renderer's
//   Y above the clip point would otherwise get an unbounded tolerance). The 2 % floor uses
//   the renderer's Y, since it is the renderer's error that the floor bounds.
// * Luminance masking uses c_00 as the encoder sees it (studio-range codes, so black is
//   c_00 = 128, not 0); the ratio c_00 / mean is floored (ThresholdParameters::
//   minimum_luminance_ratio) so black and zero blocks keep a positive, finite t.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "nodes/image/tone_curve.h"
#include "nodes/masking/luma_dct.h"

namespace r2m::masking {

enum class Strategy {
  motion_compensated,      // masking from the original coefficients c; the map is reprojected
  quantization_dependent,  // masking from the dequantised coefficients c~; no reprojection
};

enum class DcQuantisation {
  intra_dc_step,  // DC distorted by half MPEG-2's intra DC step (see the header comment)
  as_ac,          // DC through Eq. 3 exactly like an AC coefficient (the paper's formula)
};

// What Eq. 3 does with coefficients that are zero. ALGORITHMS.md takes sign(0) = +1, so an
// all-zero high-frequency band distorts by +1/2 step min_AC in every term, and the terms add
// up at pixel (0,0) of the block (every basis function peaks there: +7 x the term in code
// values). With sign(0) = 0, as C's usual sign() and an integer DCT such as the MPEG-2
// reference encoder's give, coefficients that are zero after rounding to integers get no
// worst-case error at all. `none` takes that reading, with |c| < 1/2 as "zero" since this DCT is
// float.
//
// The default is `none`, decided by which reading comes nearer the paper's Table 1.
// Mean ΔY/Y over lit pixels (pixels darker than 1 % of the frame mean left out),
// full coupled pipeline at 256x256, stats.json's mean_relative_threshold over the frames of
// `r2m run pipelines/<scene>.yaml --frames 4 (conference: 3) --resolution 256x256 --set
// encode.qscale=Q --set threshold.zero_sign=Z` (frame to frame it moves by < 0.5 % absolute):
//
//   scene                 qscale:   2      16     48
//   Cornell box, positive         4.0 %  26 %   85 %
//   Cornell box, none             2.9 %  14 %   43 %
//   conference,  positive         4.0 %  23 %   66 %
//   conference,  none             3.5 %  16 %   44 %
//   paper                         6-8 %   -     13-15 %; conference (textured) 9 % ... 39 %
//
// Both readings rise monotonically with qscale, as the paper's do. On its textured scene, the
// one the paper gives a whole series for, `none` lands on the paper's figure at qscale 48
// (44 % against 39 %) where `positive` is 1.7x over it, and `positive`'s excess grows with
// qscale, because what it adds is 1/2 step min_AC on every zero coefficient: an error that
// grows linearly with qscale in exactly the flat blocks where the coded picture shows none
// (such blocks code as DC alone). At qscale 2 the two readings differ by under 1 % absolute
// and both sit below the paper (the 2 % floor and DC dominate there). Neither reproduces the
// Cornell-box magnitude at 48 (the paper's 13-15 % is for its untextured scenes); `none` is
// 2x nearer. `positive` stays selectable (zero_sign: positive) as the literal reading.
enum class SignOfZero {
  positive,  // sign(0) = +1 (ALGORITHMS.md §5, literally)
  none,      // |c| < zero_magnitude keeps c unchanged (the default; see above)
};

struct ThresholdParameters {
  Strategy strategy = Strategy::motion_compensated;
  float display_gamma = 2.0f;                  // γ of Eq. 1
  float luminance_masking_exponent = 0.649f;   // Watson's a_T; Eq. 1 raises to γ * a_T
  float contrast_masking_exponent = 0.7f;      // Watson's w of Eq. 2
  float minimum_luminance_ratio = 1.0f / 64;   // floor on c_00 / mean c_00 (black blocks)
  float relative_floor = 0.02f;                // Eq. 4: e >= 2 % of the pixel's luminance
  DcQuantisation dc = DcQuantisation::intra_dc_step;
  SignOfZero sign_of_zero = SignOfZero::none;
  float zero_magnitude = 0.5f;                 // SignOfZero::none: |c| below this counts as zero
  image::ToneCurve tone;                       // must be the curve `tonemap` used for this frame
};

// The intra matrix in float, as the per-coefficient arithmetic wants it. Throws on a zero entry.
using QuantiserMatrix = std::array<float, 64>;
QuantiserMatrix quantiser_matrix(const std::array<std::uint8_t, 64>& entries);

// Eq. 1 per block: (c_00 / mean_dc)^(γ a_T), the factor t_ij / q_ij.
float luminance_masking_factor(float dc, float mean_dc, const ThresholdParameters& parameters);

// Eq. 1-2 for one block: masked[i] = m_ij from the masking coefficients of the block and its
// luminance factor; masked[0] = t_00.
void masked_thresholds(std::span<const float, 64> masking_coefficients, float luminance_factor,
                       const QuantiserMatrix& matrix, float contrast_exponent, std::span<float, 64> masked);

// What Eq. 3 needs besides the coefficients: the AC step multiplier and the DC handling.
struct DistortionSteps {
  float ac_step = 1.0f;          // qscale / 16
  float minimum_ac_entry = 16;   // smallest AC entry of the intra matrix
  float dc_step = 8.0f;          // intra_dc_mult (DcQuantisation::intra_dc_step only)
  DcQuantisation dc = DcQuantisation::intra_dc_step;
  float signless_below = 0.0f;   // |c| below this keeps c unchanged (SignOfZero::none); 0: never
};
DistortionSteps distortion_steps(const LumaDct& dct, int quantiser_scale, DcQuantisation dc);

// Eq. 3: the worst-case distorted coefficients of one block from its original coefficients,
// its masked thresholds (masked_thresholds) and luminance factor (for the DC rule).
void worst_case_block(std::span<const float, 64> original, std::span<const float, 64> masked,
                      float luminance_factor, const QuantiserMatrix& matrix, const DistortionSteps& steps,
                      std::span<float, 64> distorted);

// Orthonormal 2-D inverse DCT-II of one block (natural order in, row-major pixels out).
void inverse_dct_8x8(std::span<const float, 64> coefficients, std::span<float, 64> pixels);

// ToneCurve::luma_code_to_linear, evaluated for whole blocks. Two ways, same function:
// * closed form: the studio power curve pow(clamp((code - 16) / 219, 0, 1), gamma) / exposure
//   with fast_pow, which vectorises (16 lanes here; the table's per-pixel loads do not, and the
//   lookups were 60 % of the frame's cost). Used only after the constructor has checked that it
//   reproduces the ToneCurve at every 1/32 code within 4e-6 of white, so a change to
//   tone_curve.h silently falls back to the table instead of silently disagreeing with it.
// * table: every 1/32 code over [0, 255], interpolated linearly; a knot sits on every integer
//   code, so the clip points 16 and 235 are exact; elsewhere the error is below 1e-8 of white.
class InverseToneMapping {
 public:
  enum class Evaluation { closed_form_when_exact, table };
  explicit InverseToneMapping(const image::ToneCurve& curve,
                              Evaluation evaluation = Evaluation::closed_form_when_exact);
  bool uses_closed_form() const { return closed_form_; }

  float operator()(float code) const { return closed_form_ ? closed_form(code) : tabulated(code); }
  void convert(std::span<const float, 64> codes, std::span<float, 64> linear) const;

 private:
  float closed_form(float code) const;
  float tabulated(float code) const {
    const float scaled = code * knots_per_code;
    const float position = scaled < 0.0f ? 0.0f : (scaled > last_knot ? last_knot : scaled);
    const int index = std::min(static_cast<int>(position), static_cast<int>(last_knot) - 1);
    const float fraction = position - static_cast<float>(index);
    return values_[index] + fraction * slopes_[index];
  }

  static constexpr float knots_per_code = 32.0f;
  static constexpr float last_knot = 255.0f * knots_per_code;
  std::vector<float> values_;
  std::vector<float> slopes_;  // values_[i + 1] - values_[i]
  float gamma_ = 1.0f;
  float inverse_exposure_ = 1.0f;
  bool closed_form_ = false;
};

// Eq. 1-4 over a frame. Built once per parameter set (the inverse tone map is its only state), then
// reused frame after frame; compute() allocates nothing and is safe to call concurrently.
class ThresholdModel {
 public:
  explicit ThresholdModel(const ThresholdParameters& parameters);
  const ThresholdParameters& parameters() const { return parameters_; }

  // e_xy (Eq. 4) for every displayed pixel. `luminance` is the renderer's linear Y of the same
  // frame, `width` x `height` row-major like `tolerance`. The display may be smaller than the
  // coded frame the DCT covers (dct.width, dct.height: whole 8x8 blocks, padded by the
  // encoder); the padding's blocks still count towards the mean DC, as the encoder codes them.
  // `macroblock_quantiser_scale`, when not empty, holds the quantiser_scale of every coded
  // 16x16 macroblock (raster order) for an encoder that adapts it per macroblock; otherwise
  // dct.quantiser_scale applies to the whole frame.
  void compute(const LumaDct& dct, std::span<const float> luminance, int width, int height,
               std::span<float> tolerance, std::span<const int> macroblock_quantiser_scale = {}) const;

  // The mean DC of the coefficients masking reads (c or c~ by strategy): c̄_00 of Eq. 1.
  double mean_dc(const LumaDct& dct) const;

 private:
  ThresholdParameters parameters_;
  InverseToneMapping inverse_tone_;
};

// Eq. 5: threshold(t) = e where the pixel has no valid correspondence in frame t-1, else
// (1 - w) e + w previous. `previous` is the map of frame t-1 already carried into frame t's
// pixel grid (the `reproject` node's job); `valid` is 1 where that carry found a match, and
// empty when every pixel has one. Empty `previous` (frame 0) passes e through.
void temporal_blend(std::span<const float> tolerance, std::span<const float> previous,
                    std::span<const std::uint8_t> valid, float weight, std::span<float> threshold);

// The carry step of the `intra_propagated` strategy (the paper's future work):
// Eq. 1-4 run only on I-pictures, and every other picture of the GOP gets the I-picture's map
// carried along the exact motion (the `reproject` node's job, frame by frame). This fills the
// map of such a picture: threshold = relaxation * carried where the carry found a
// correspondence, never below relative_floor * Y; relative_floor * Y (the 2 % rule) where it
// did not. relaxation >= 1 loosens non-reference (B) pictures, whose errors no other picture
// predicts from; 1 for reference pictures. Apply it to the unrelaxed carried map each time,
// never to an already relaxed one, or B-pictures in a row compound it.
void carry_threshold(std::span<const float> carried, std::span<const std::uint8_t> valid,
                     std::span<const float> luminance, float relative_floor, float relaxation,
                     std::span<float> threshold);

}  // namespace r2m::masking

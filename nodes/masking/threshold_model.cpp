#include "nodes/masking/threshold_model.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <string>

#include "nodes/masking/fast_math.h"

namespace r2m::masking {
namespace {

// basis[k * 8 + n] = α(k) cos((2n + 1) k π / 16): the orthonormal DCT-II matrix, row k.
std::array<float, 64> make_dct_basis() {
  std::array<float, 64> basis{};
  for (int k = 0; k < 8; ++k) {
    const double alpha = k == 0 ? std::sqrt(1.0 / 8.0) : std::sqrt(2.0 / 8.0);
    for (int n = 0; n < 8; ++n) basis[k * 8 + n] = static_cast<float>(alpha * std::cos((2 * n + 1) * k * std::numbers::pi / 16.0));
  }
  return basis;
}
const std::array<float, 64> dct_basis = make_dct_basis();


void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument("dct_threshold: " + message);
}

}  // namespace

float luminance_masking_factor(float dc, float mean_dc, const ThresholdParameters& parameters) {
  // A frame whose mean DC is zero is uniformly black: no block is darker than the mean.
  const float ratio = mean_dc > 0.0f ? dc / mean_dc : 1.0f;
  return std::pow(std::max(ratio, parameters.minimum_luminance_ratio),
                  parameters.display_gamma * parameters.luminance_masking_exponent);
}

void masked_thresholds(std::span<const float, 64> masking_coefficients, float luminance_factor,
                       const QuantiserMatrix& matrix, float contrast_exponent, std::span<float, 64> masked) {
  for (int i = 0; i < 64; ++i) {
    const float threshold = matrix[i] * luminance_factor;
    // max(1, |c/t|^w) = max(1, |c/t|)^w for w > 0, and fast_pow(1, w) is exactly 1.
    const float ratio = std::fabs(masking_coefficients[i]) / threshold;
    masked[i] = threshold * fast_pow(ratio > 1.0f ? ratio : 1.0f, contrast_exponent);
  }
  masked[0] = matrix[0] * luminance_factor;  // no contrast masking of DC
}

DistortionSteps distortion_steps(const LumaDct& dct, int quantiser_scale, DcQuantisation dc) {
  require(quantiser_scale >= 1 && quantiser_scale <= 112,
          "quantiser_scale " + std::to_string(quantiser_scale) + " outside MPEG's 1..112");
  require(dct.intra_dc_precision_bits >= 8 && dct.intra_dc_precision_bits <= 11,
          "intra_dc_precision_bits " + std::to_string(dct.intra_dc_precision_bits) + " outside 8..11");
  DistortionSteps steps;
  steps.ac_step = static_cast<float>(quantiser_scale) / 16.0f;
  steps.minimum_ac_entry = *std::min_element(dct.intra_matrix.begin() + 1, dct.intra_matrix.end());
  steps.dc_step = static_cast<float>(8 >> (dct.intra_dc_precision_bits - 8));
  steps.dc = dc;
  return steps;
}

void worst_case_block(std::span<const float, 64> original, std::span<const float, 64> masked,
                      float luminance_factor, const QuantiserMatrix& matrix, const DistortionSteps& steps,
                      std::span<float, 64> distorted) {
  const float half_step = 0.5f * steps.ac_step;
  const float vanished_value = half_step * steps.minimum_ac_entry;
  for (int i = 0; i < 64; ++i) {
    const float coefficient = original[i];
    const float sign = coefficient >= 0.0f ? 1.0f : -1.0f;
    const bool vanishes = std::fabs(coefficient) < half_step * matrix[i];
    const float kept = coefficient + sign * half_step * masked[i];
    const bool signless = std::fabs(coefficient) < steps.signless_below;
    distorted[i] = signless ? coefficient : (vanishes ? sign * vanished_value : kept);
  }
  if (steps.dc == DcQuantisation::intra_dc_step) {
    const float sign = original[0] >= 0.0f ? 1.0f : -1.0f;
    distorted[0] = original[0] + 0.5f * sign * steps.dc_step * luminance_factor;
  }
}

QuantiserMatrix quantiser_matrix(const std::array<std::uint8_t, 64>& entries) {
  QuantiserMatrix matrix{};
  for (int i = 0; i < 64; ++i) {
    require(entries[i] > 0, "intra matrix has a zero entry");
    matrix[i] = entries[i];
  }
  return matrix;
}

void inverse_dct_8x8(std::span<const float, 64> coefficients, std::span<float, 64> pixels) {
  // pixels = B^T F B with B the basis: first every row v of F against the basis rows
  // (horizontal frequencies u -> columns x), then the columns (vertical frequencies v ->
  // rows y). Each row of 8 floats is one GCC/Clang vector, so a pass is 64 vector
  // multiply-adds with scalar broadcasts; plain loops left the compiler spilling the
  // accumulators (4.6x slower, measured).
  using Row = float __attribute__((vector_size(32)));
  Row basis_rows[8];
  for (int k = 0; k < 8; ++k) std::memcpy(&basis_rows[k], dct_basis.data() + k * 8, sizeof(Row));
  Row horizontal[8];
  for (int v = 0; v < 8; ++v) {
    Row sum = coefficients[v * 8] * basis_rows[0];
    for (int u = 1; u < 8; ++u) sum += coefficients[v * 8 + u] * basis_rows[u];
    horizontal[v] = sum;
  }
  for (int y = 0; y < 8; ++y) {
    Row sum = dct_basis[y] * horizontal[0];
    for (int v = 1; v < 8; ++v) sum += dct_basis[v * 8 + y] * horizontal[v];
    std::memcpy(pixels.data() + y * 8, &sum, sizeof(Row));
  }
}

InverseToneMapping::InverseToneMapping(const image::ToneCurve& curve, Evaluation evaluation)
    : gamma_(curve.gamma), inverse_exposure_(1.0f / curve.exposure) {
  const int knots = static_cast<int>(last_knot) + 1;
  values_.resize(knots);
  slopes_.resize(knots);
  for (int i = 0; i < knots; ++i) values_[i] = curve.luma_code_to_linear(static_cast<float>(i) / knots_per_code);
  for (int i = 0; i + 1 < knots; ++i) slopes_[i] = values_[i + 1] - values_[i];
  slopes_[knots - 1] = 0.0f;
  if (evaluation == Evaluation::table) return;
  const double white = 1.0 / curve.exposure;
  double worst = 0.0;
  for (int i = 0; i < 2 * knots; ++i) {  // knots and the midpoints between them
    const float code = static_cast<float>(i) / (2.0f * knots_per_code);
    worst = std::max(worst, std::fabs(static_cast<double>(closed_form(code)) - curve.luma_code_to_linear(code)));
  }
  closed_form_ = worst <= 4e-6 * white;
}

namespace {

// The studio power curve of ToneCurve::luma_code_to_linear, written so that it vectorises.
inline float studio_power_curve(float code, float gamma, float inverse_exposure) {
  const float scaled = (code - 16.0f) / 219.0f;  // as ToneCurve divides: 235 maps to exactly 1
  const float display = scaled < 0.0f ? 0.0f : (scaled > 1.0f ? 1.0f : scaled);
  // fast_log2 needs a positive normal argument; black itself is exactly 0.
  const float safe = display > 1e-30f ? display : 1e-30f;
  const float linear = fast_pow(safe, gamma) * inverse_exposure;
  return display > 0.0f ? linear : 0.0f;
}

}  // namespace

float InverseToneMapping::closed_form(float code) const {
  return studio_power_curve(code, gamma_, inverse_exposure_);
}

void InverseToneMapping::convert(std::span<const float, 64> codes, std::span<float, 64> linear) const {
  if (closed_form_) {
    // Locals, not members: a store to `linear` could otherwise alias them, and the compiler
    // then keeps a scalar loop of calls (measured 8x slower).
    const float gamma = gamma_;
    const float inverse_exposure = inverse_exposure_;
    for (int i = 0; i < 64; ++i) linear[i] = studio_power_curve(codes[i], gamma, inverse_exposure);
  } else {
    for (int i = 0; i < 64; ++i) linear[i] = tabulated(codes[i]);
  }
}

ThresholdModel::ThresholdModel(const ThresholdParameters& parameters)
    : parameters_(parameters), inverse_tone_(parameters.tone) {
  require(parameters.display_gamma > 0.0f, "display gamma must be positive");
  require(parameters.contrast_masking_exponent > 0.0f, "contrast masking exponent must be positive");
  require(parameters.minimum_luminance_ratio > 0.0f, "minimum luminance ratio must be positive");
  require(parameters.relative_floor >= 0.0f, "relative floor must not be negative");
}

double ThresholdModel::mean_dc(const LumaDct& dct) const {
  const std::vector<float>& source =
      parameters_.strategy == Strategy::motion_compensated ? dct.original : dct.dequantized;
  const std::size_t blocks = source.size() / 64;
  if (blocks == 0) return 0.0;
  double sum = 0.0;
  for (std::size_t k = 0; k < blocks; ++k) sum += source[k * 64];
  return sum / static_cast<double>(blocks);
}

void ThresholdModel::compute(const LumaDct& dct, std::span<const float> luminance, int width, int height,
                             std::span<float> tolerance, std::span<const int> macroblock_quantiser_scale) const {
  const int coded_width = dct.width;
  const int coded_height = dct.height;
  require(coded_width > 0 && coded_height > 0 && coded_width % 8 == 0 && coded_height % 8 == 0,
          "coded frame " + std::to_string(coded_width) + "x" + std::to_string(coded_height) +
              " is not whole 8x8 blocks");
  require(width > 0 && height > 0 && width <= coded_width && height <= coded_height,
          "display " + std::to_string(width) + "x" + std::to_string(height) + " does not fit the coded frame " +
              std::to_string(coded_width) + "x" + std::to_string(coded_height));
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  const std::size_t blocks_x = dct.blocks_x();
  const std::size_t coefficients = static_cast<std::size_t>(coded_width) * coded_height;  // 64 per 64 pixels
  const bool from_original = parameters_.strategy == Strategy::motion_compensated;
  const std::vector<float>& masking_source = from_original ? dct.original : dct.dequantized;
  require(dct.original.size() == coefficients, "original coefficients do not cover the coded frame");
  require(masking_source.size() == coefficients, "dequantised coefficients do not cover the coded frame");
  require(luminance.size() == pixels, "luminance buffer is not width x height");
  require(tolerance.size() == pixels, "tolerance buffer is not width x height");
  const QuantiserMatrix matrix = quantiser_matrix(dct.intra_matrix);
  const int macroblocks_x = coded_width / 16;
  if (!macroblock_quantiser_scale.empty()) {
    require(coded_width % 16 == 0 && coded_height % 16 == 0, "per-macroblock qscale needs whole macroblocks");
    require(macroblock_quantiser_scale.size() == static_cast<std::size_t>(macroblocks_x) * (coded_height / 16),
            "per-macroblock qscale map does not cover the frame");
    for (int scale : macroblock_quantiser_scale) distortion_steps(dct, scale, parameters_.dc);  // validates
  }
  DistortionSteps frame_steps = distortion_steps(dct, dct.quantiser_scale, parameters_.dc);
  if (parameters_.sign_of_zero == SignOfZero::none) frame_steps.signless_below = parameters_.zero_magnitude;
  const float mean = static_cast<float>(mean_dc(dct));
  const ThresholdParameters& p = parameters_;

  // Block rows and columns that hold displayed pixels; the rest is the encoder's padding.
  const int block_rows = (height + 7) / 8;
  const std::size_t block_columns = (static_cast<std::size_t>(width) + 7) / 8;
  tbb::parallel_for(tbb::blocked_range<int>(0, block_rows), [&](const tbb::blocked_range<int>& rows) {
    alignas(64) float masked[64];
    alignas(64) float distorted[64];
    alignas(64) float original_pixels[64];
    alignas(64) float distorted_pixels[64];
    for (int by = rows.begin(); by != rows.end(); ++by) {
      const int rows_shown = std::min(8, height - by * 8);
      for (std::size_t bx = 0; bx < block_columns; ++bx) {
        const std::size_t block = by * blocks_x + bx;
        DistortionSteps steps = frame_steps;
        if (!macroblock_quantiser_scale.empty())
          steps.ac_step = static_cast<float>(macroblock_quantiser_scale[(by / 2) * macroblocks_x + bx / 2]) / 16.0f;
        const std::span<const float, 64> original(dct.original.data() + block * 64, 64);
        const std::span<const float, 64> masking(masking_source.data() + block * 64, 64);
        const float luminance_factor = luminance_masking_factor(masking[0], mean, p);
        masked_thresholds(masking, luminance_factor, matrix, p.contrast_masking_exponent, masked);
        worst_case_block(original, masked, luminance_factor, matrix, steps, distorted);
        inverse_dct_8x8(original, original_pixels);
        inverse_dct_8x8(distorted, distorted_pixels);
        inverse_tone_.convert(original_pixels, original_pixels);
        inverse_tone_.convert(distorted_pixels, distorted_pixels);
        const int columns_shown = std::min<int>(8, width - static_cast<int>(bx) * 8);
        for (int y = 0; y < rows_shown; ++y) {
          const std::size_t row = (static_cast<std::size_t>(by) * 8 + y) * width + bx * 8;
          const float* renderer = luminance.data() + row;
          float* out = tolerance.data() + row;
          for (int x = 0; x < columns_shown; ++x) {
            const float change = std::fabs(distorted_pixels[y * 8 + x] - original_pixels[y * 8 + x]);
            const float floor = p.relative_floor * renderer[x];
            out[x] = change > floor ? change : floor;
          }
        }
      }
    }
  });
}

void temporal_blend(std::span<const float> tolerance, std::span<const float> previous,
                    std::span<const std::uint8_t> valid, float weight, std::span<float> threshold) {
  require(weight >= 0.0f && weight <= 1.0f, "blend weight outside [0, 1]");
  require(threshold.size() == tolerance.size(), "threshold buffer differs in size from the tolerance");
  if (previous.empty()) {
    std::copy(tolerance.begin(), tolerance.end(), threshold.begin());
    return;
  }
  require(previous.size() == tolerance.size() && (valid.empty() || valid.size() == tolerance.size()),
          "previous map or validity mask differs in size from the tolerance");
  if (valid.empty()) {
    for (std::size_t i = 0; i < tolerance.size(); ++i) threshold[i] = (1.0f - weight) * tolerance[i] + weight * previous[i];
    return;
  }
  for (std::size_t i = 0; i < tolerance.size(); ++i) {
    const float blended = (1.0f - weight) * tolerance[i] + weight * previous[i];
    threshold[i] = valid[i] ? blended : tolerance[i];
  }
}

void carry_threshold(std::span<const float> carried, std::span<const std::uint8_t> valid,
                     std::span<const float> luminance, float relative_floor, float relaxation,
                     std::span<float> threshold) {
  require(relaxation >= 1.0f, "relaxation below 1 would tighten a carried map");
  require(relative_floor >= 0.0f, "relative floor must not be negative");
  require(carried.size() == luminance.size() && threshold.size() == luminance.size() &&
              (valid.empty() || valid.size() == luminance.size()),
          "carried map, validity mask and luminance differ in size");
  for (std::size_t i = 0; i < luminance.size(); ++i) {
    const float floor = relative_floor * luminance[i];
    const float relaxed = relaxation * carried[i];
    const bool holds = valid.empty() || valid[i] != 0;
    threshold[i] = holds && relaxed > floor ? relaxed : floor;
  }
}

}  // namespace r2m::masking

#include "nodes/masking/adaptive_quantisation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace r2m::masking {
namespace {

void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument("adaptive quantisation: " + message);
}

}  // namespace

std::vector<float> block_masking_factors(const LumaDct& dct, const ThresholdParameters& parameters) {
  require(dct.width > 0 && dct.height > 0 && dct.width % 8 == 0 && dct.height % 8 == 0,
          "frame is not whole 8x8 blocks");
  const std::size_t blocks = static_cast<std::size_t>(dct.blocks_x()) * dct.blocks_y();
  require(dct.original.size() == blocks * 64, "original coefficients do not cover the frame");
  const QuantiserMatrix matrix = quantiser_matrix(dct.intra_matrix);
  double mean_dc = 0.0;
  for (std::size_t k = 0; k < blocks; ++k) mean_dc += dct.original[k * 64];
  mean_dc /= static_cast<double>(blocks);
  std::array<float, 64> inverse_matrix{};
  for (int i = 0; i < 64; ++i) inverse_matrix[i] = 1.0f / matrix[i];

  std::vector<float> factors(blocks);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 64), [&](const tbb::blocked_range<std::size_t>& range) {
    alignas(64) float masked[64];
    for (std::size_t k = range.begin(); k != range.end(); ++k) {
      const std::span<const float, 64> c(dct.original.data() + k * 64, 64);
      const float luminance_factor = luminance_masking_factor(c[0], static_cast<float>(mean_dc), parameters);
      masked_thresholds(c, luminance_factor, matrix, parameters.contrast_masking_exponent, masked);
      float sum = 0.0f;
      for (int i = 1; i < 64; ++i) sum += masked[i] * inverse_matrix[i];
      factors[k] = sum / 63.0f;
    }
  });
  return factors;
}

std::vector<float> macroblock_qscale_multipliers(const LumaDct& dct, const ThresholdParameters& parameters,
                                                 const AdaptiveQuantisation& adaptive) {
  require(dct.width % 16 == 0 && dct.height % 16 == 0, "frame is not whole macroblocks");
  require(adaptive.minimum_multiplier > 0.0f && adaptive.minimum_multiplier <= 1.0f &&
              adaptive.maximum_multiplier >= 1.0f,
          "multiplier range must contain 1 and stay positive");
  require(adaptive.strength >= 0.0f, "strength must not be negative");
  const std::vector<float> block_factors = block_masking_factors(dct, parameters);
  const int blocks_x = dct.blocks_x();
  const int macroblocks_x = dct.width / 16;
  const int macroblocks_y = dct.height / 16;
  std::vector<double> log_factor(static_cast<std::size_t>(macroblocks_x) * macroblocks_y);
  for (int my = 0; my < macroblocks_y; ++my)
    for (int mx = 0; mx < macroblocks_x; ++mx) {
      const std::size_t top_left = static_cast<std::size_t>(2 * my) * blocks_x + 2 * mx;
      const float least_masked = std::min({block_factors[top_left], block_factors[top_left + 1],
                                           block_factors[top_left + blocks_x], block_factors[top_left + blocks_x + 1]});
      log_factor[static_cast<std::size_t>(my) * macroblocks_x + mx] = adaptive.strength * std::log(least_masked);
    }

  // Find the offset b with Σ clamp(a_k - b, log min, log max) = 0. The sum falls monotonically
  // in b, is >= 0 at b = min a - log max and <= 0 at b = max a - log min.
  const double low_log = std::log(adaptive.minimum_multiplier);
  const double high_log = std::log(adaptive.maximum_multiplier);
  const auto clamped_sum = [&](double offset) {
    double sum = 0.0;
    for (double a : log_factor) sum += std::clamp(a - offset, low_log, high_log);
    return sum;
  };
  const auto [smallest, largest] = std::minmax_element(log_factor.begin(), log_factor.end());
  double below = *smallest - high_log;
  double above = *largest - low_log;
  for (int iteration = 0; iteration < 100 && above - below > 1e-12; ++iteration) {
    const double middle = 0.5 * (below + above);
    (clamped_sum(middle) > 0.0 ? below : above) = middle;
  }
  const double offset = 0.5 * (below + above);
  std::vector<float> multipliers(log_factor.size());
  for (std::size_t k = 0; k < log_factor.size(); ++k)
    multipliers[k] = static_cast<float>(std::exp(std::clamp(log_factor[k] - offset, low_log, high_log)));
  return multipliers;
}

std::vector<int> macroblock_quantiser_scales(std::span<const float> multipliers, int base_quantiser_scale,
                                             int minimum, int maximum) {
  require(minimum >= 1 && maximum <= 112 && minimum <= maximum, "quantiser_scale range outside 1..112");
  std::vector<int> scales(multipliers.size());
  for (std::size_t k = 0; k < multipliers.size(); ++k)
    scales[k] = std::clamp(static_cast<int>(std::lround(base_quantiser_scale * multipliers[k])), minimum, maximum);
  return scales;
}

}  // namespace r2m::masking

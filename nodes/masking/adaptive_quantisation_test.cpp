#include "nodes/masking/adaptive_quantisation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <vector>

namespace r2m::masking {
namespace {

// A frame built directly in the DCT domain: every block gets a DC and, optionally, one AC
// coefficient (0,1) of the given amplitude.
LumaDct frame(int macroblocks_x, int macroblocks_y, const std::vector<std::pair<float, float>>& dc_and_ac_per_block) {
  LumaDct dct;
  dct.width = macroblocks_x * 16;
  dct.height = macroblocks_y * 16;
  dct.quantiser_scale = 16;
  dct.intra_matrix = mpeg2_default_intra_matrix;
  const std::size_t blocks = static_cast<std::size_t>(dct.blocks_x()) * dct.blocks_y();
  dct.original.assign(blocks * 64, 0.0f);
  for (std::size_t k = 0; k < blocks; ++k) {
    dct.original[k * 64] = dc_and_ac_per_block[k % dc_and_ac_per_block.size()].first;
    dct.original[k * 64 + 1] = dc_and_ac_per_block[k % dc_and_ac_per_block.size()].second;
  }
  dct.dequantized = dct.original;
  return dct;
}

double geometric_mean(const std::vector<float>& values) {
  double log_sum = 0.0;
  for (float v : values) log_sum += std::log(v);
  return std::exp(log_sum / static_cast<double>(values.size()));
}

TEST(BlockMaskingFactors, MeanAcElevationByHand) {
  // Two blocks at the mean DC (luminance factor 1): a flat one (factor 1) and one with
  // c_01 = 160 = 10 q_01, whose m_01 / q_01 = 10^0.7 = 5.0118723; mean over 63 AC terms.
  const LumaDct dct = frame(1, 1, {{1024.0f, 0.0f}, {1024.0f, 160.0f}});
  const std::vector<float> factors = block_masking_factors(dct, ThresholdParameters{});
  ASSERT_EQ(factors.size(), 4u);
  EXPECT_NEAR(factors[0], 1.0f, 1e-6);
  EXPECT_NEAR(factors[1], (62.0 + 5.0118723) / 63.0, 1e-5);
  // A block at half the mean DC: luminance factor 0.5^1.298 for every AC term.
  const LumaDct darker = frame(1, 1, {{512.0f, 0.0f}, {1536.0f, 0.0f}});
  EXPECT_NEAR(block_masking_factors(darker, ThresholdParameters{})[0], 0.40668960, 1e-6);
}

TEST(MacroblockMultipliers, GeometricMeanIsOneAndMaskedMacroblocksGetCoarser) {
  // 4 x 2 macroblocks: the 2 x 8 block rows alternate bright-textured and dark-flat columns
  // pairwise, so macroblock columns 0, 2 are textured and 1, 3 flat.
  LumaDct dct = frame(4, 2, {{1024.0f, 0.0f}});
  for (int by = 0; by < dct.blocks_y(); ++by)
    for (int bx = 0; bx < dct.blocks_x(); ++bx) {
      const std::size_t k = static_cast<std::size_t>(by) * dct.blocks_x() + bx;
      const bool textured = (bx / 2) % 2 == 0;
      dct.original[k * 64] = textured ? 1400.0f : 600.0f;
      dct.original[k * 64 + 1] = textured ? 300.0f : 0.0f;
      dct.original[k * 64 + 9] = textured ? -200.0f : 0.0f;
    }
  const AdaptiveQuantisation adaptive{1.0f, 0.25f, 4.0f};
  const std::vector<float> multipliers = macroblock_qscale_multipliers(dct, ThresholdParameters{}, adaptive);
  ASSERT_EQ(multipliers.size(), 8u);
  EXPECT_NEAR(geometric_mean(multipliers), 1.0, 1e-6);
  for (int my = 0; my < 2; ++my)
    for (int mx = 0; mx < 4; ++mx) {
      const float m = multipliers[my * 4 + mx];
      EXPECT_TRUE(mx % 2 == 0 ? m > 1.0f : m < 1.0f) << mx << "," << my << ": " << m;
    }
  // Two kinds of macroblock in equal number: μ_textured = sqrt(f_t / f_f), μ_flat its inverse.
  const std::vector<float> factors = block_masking_factors(dct, ThresholdParameters{});
  EXPECT_NEAR(multipliers[0], std::sqrt(factors[0] / factors[2]), 1e-5);
  EXPECT_NEAR(multipliers[0] * multipliers[1], 1.0, 1e-5);
}

TEST(MacroblockMultipliers, LeastMaskedBlockDecides) {
  // One macroblock whose top-left block is flat and the other three textured, beside a
  // macroblock that is flat throughout: equal minima, so both get multiplier 1.
  LumaDct dct = frame(2, 1, {{1024.0f, 0.0f}});
  for (std::size_t k : {1u, 4u, 5u}) dct.original[k * 64 + 1] = 400.0f;  // blocks (1,0), (0,1), (1,1)
  const std::vector<float> multipliers = macroblock_qscale_multipliers(dct, ThresholdParameters{}, AdaptiveQuantisation{});
  EXPECT_NEAR(multipliers[0], 1.0f, 1e-6);
  EXPECT_NEAR(multipliers[1], 1.0f, 1e-6);
}

TEST(MacroblockMultipliers, ClampingKeepsTheGeometricMean) {
  // One strongly masked macroblock among seven flat ones: every AC term of its blocks is
  // 100 q_01, so f = 100^0.7 = 25.1 and unclamped μ_0 = f^(7/8) = 16.7; the clamp at 2 binds
  // and the seven others settle at 2^(-1/7).
  LumaDct dct = frame(8, 1, {{1024.0f, 0.0f}});
  for (std::size_t k : {0u, 1u, 16u, 17u})  // macroblock 0
    for (int i = 1; i < 64; ++i) dct.original[k * 64 + i] = 1600.0f;
  const std::vector<float> multipliers = macroblock_qscale_multipliers(dct, ThresholdParameters{}, AdaptiveQuantisation{});
  EXPECT_NEAR(multipliers[0], 2.0f, 1e-5);
  for (int k = 1; k < 8; ++k) EXPECT_NEAR(multipliers[k], std::pow(2.0, -1.0 / 7.0), 1e-5) << k;
  EXPECT_NEAR(geometric_mean(multipliers), 1.0, 1e-6);
}

TEST(MacroblockMultipliers, StrengthZeroAndUniformFramesGiveOne) {
  LumaDct textured = frame(3, 2, {{900.0f, 250.0f}, {300.0f, 0.0f}, {1800.0f, -40.0f}});
  for (float m : macroblock_qscale_multipliers(textured, ThresholdParameters{}, AdaptiveQuantisation{0.0f, 0.5f, 2.0f}))
    EXPECT_NEAR(m, 1.0f, 1e-6);
  const LumaDct uniform = frame(3, 2, {{700.0f, 50.0f}});
  for (float m : macroblock_qscale_multipliers(uniform, ThresholdParameters{}, AdaptiveQuantisation{}))
    EXPECT_NEAR(m, 1.0f, 1e-6);
  EXPECT_THROW(macroblock_qscale_multipliers(uniform, ThresholdParameters{}, AdaptiveQuantisation{1.0f, 1.5f, 2.0f}),
               std::invalid_argument);
}

TEST(MacroblockQuantiserScales, RoundAndClampToTheLegalRange) {
  const std::vector<float> multipliers = {0.5f, 1.0f, 2.0f, 10.0f, 0.01f};
  EXPECT_EQ(macroblock_quantiser_scales(multipliers, 16), (std::vector<int>{8, 16, 32, 112, 1}));
  EXPECT_EQ(macroblock_quantiser_scales(multipliers, 3, 2, 62), (std::vector<int>{2, 3, 6, 30, 2}));
  EXPECT_THROW(macroblock_quantiser_scales(multipliers, 16, 0, 62), std::invalid_argument);
}

}  // namespace
}  // namespace r2m::masking

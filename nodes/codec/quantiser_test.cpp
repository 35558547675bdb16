#include "nodes/codec/quantiser.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <random>

namespace r2m::codec {
namespace {

TEST(Quantiser, ScaleTablesFollowTable7_6) {
  EXPECT_EQ(quantiser_scale_from_code(1, false), 2);
  EXPECT_EQ(quantiser_scale_from_code(31, false), 62);
  EXPECT_EQ(quantiser_scale_from_code(1, true), 1);
  EXPECT_EQ(quantiser_scale_from_code(9, true), 10);
  EXPECT_EQ(quantiser_scale_from_code(31, true), 112);
  for (int code = 1; code <= 31; ++code)
    for (bool nonlinear : {false, true})
      EXPECT_EQ(nearest_quantiser_scale_code(quantiser_scale_from_code(code, nonlinear), nonlinear), code);
  EXPECT_TRUE(is_legal_quantiser_scale(48, false));
  EXPECT_FALSE(is_legal_quantiser_scale(47, false));
  EXPECT_FALSE(is_legal_quantiser_scale(0, false));
  EXPECT_FALSE(is_legal_quantiser_scale(9, true));
}

TEST(Quantiser, ZigzagIsAPermutation) {
  std::array<bool, 64> seen{};
  for (std::uint8_t index : kZigzagScan) seen[index] = true;
  for (bool value : seen) EXPECT_TRUE(value);
  EXPECT_EQ(kZigzagScan[2], 8);
  EXPECT_EQ(kZigzagScan[63], 63);
}

// Reconstruction error stays within a step, mismatch control makes the sum odd (MPEG-2),
// oddification makes every nonzero coefficient odd (MPEG-1), and nothing leaves the 12-bit range.
TEST(Quantiser, ReconstructionObeysTheStandardsRules) {
  std::mt19937 random(3);
  std::normal_distribution<float> ac(0.f, 200.f);
  std::uniform_real_distribution<float> dc(0.f, 2040.f);
  for (VideoStandard standard : {VideoStandard::mpeg2, VideoStandard::mpeg1})
    for (int quantiser_scale : {2, 8, 31 * 2}) {
      QuantiserSetup setup;
      setup.standard = standard;
      setup.quantiser_scale = quantiser_scale;
      const QuantiserSteps intra_steps = make_quantiser_steps(kDefaultIntraMatrix, quantiser_scale);
      const QuantiserSteps inter_steps = make_quantiser_steps(kDefaultNonIntraMatrix, quantiser_scale);
      for (int n = 0; n < 300; ++n) {
        float coefficients[64];
        coefficients[0] = dc(random);
        for (int i = 1; i < 64; ++i) coefficients[i] = ac(random) / (1 + i / 8);
        std::int16_t levels[64], reconstructed[64];
        quantise_intra(coefficients, kDefaultIntraMatrix, intra_steps, setup, levels);
        dequantise_intra(levels, kDefaultIntraMatrix, setup, reconstructed);
        int sum = 0;
        for (int i = 0; i < 64; ++i) {
          sum += reconstructed[i];
          EXPECT_GE(reconstructed[i], -2048);
          EXPECT_LE(reconstructed[i], 2047);
          const float step = kDefaultIntraMatrix[i] * quantiser_scale / 16.f;
          const bool level_limited = std::abs(levels[i]) == max_level(standard);
          if (i > 0 && !level_limited) {
            EXPECT_LE(std::abs(reconstructed[i] - coefficients[i]), step + 1.f) << i;
          }
          if (standard == VideoStandard::mpeg1 && i > 0 && reconstructed[i] != 0) {
            EXPECT_NE(reconstructed[i] % 2, 0);
          }
        }
        EXPECT_NEAR(reconstructed[0], coefficients[0], 4.01f);
        if (standard == VideoStandard::mpeg2) {
          EXPECT_EQ(sum & 1, 1);
        }

        quantise_non_intra(coefficients + 0, kDefaultNonIntraMatrix, inter_steps, setup, levels);
        dequantise_non_intra(levels, kDefaultNonIntraMatrix, setup, reconstructed);
        sum = 0;
        for (int i = 0; i < 64; ++i) {
          sum += reconstructed[i];
          if (levels[i] != 0) {
            EXPECT_GE(std::abs(reconstructed[i]), quantiser_scale * 1.5 - 1);
          }
          if (standard == VideoStandard::mpeg1 && reconstructed[i] != 0) {
            EXPECT_NE(reconstructed[i] % 2, 0);
          }
        }
        if (standard == VideoStandard::mpeg2) {
          EXPECT_EQ(sum & 1, 1);
        }
      }
    }
}

TEST(Quantiser, VectorisedVersionsMatchTheScalarReference) {
  std::mt19937 random(9);
  std::normal_distribution<float> ac(0.f, 300.f);
  QuantiserMatrix matrix = kDefaultIntraMatrix;
  matrix[20] = 200;
  for (VideoStandard standard : {VideoStandard::mpeg2, VideoStandard::mpeg1})
    for (int quantiser_scale : {1, 2, 9, 40, 112}) {
      QuantiserSetup setup;
      setup.standard = standard;
      setup.quantiser_scale = quantiser_scale;
      const QuantiserSteps steps = make_quantiser_steps(matrix, quantiser_scale);
      for (int n = 0; n < 200; ++n) {
        float coefficients[64];
        for (float& c : coefficients) c = ac(random) * (n % 3 == 0 ? 8.f : 1.f);
        coefficients[0] = std::abs(coefficients[0]);
        std::int16_t fast[64], slow[64], fast_out[64], slow_out[64];
        quantise_intra(coefficients, matrix, steps, setup, fast);
        reference_quantise_intra(coefficients, matrix, steps, setup, slow);
        ASSERT_TRUE(std::equal(fast, fast + 64, slow));
        dequantise_intra(fast, matrix, setup, fast_out);
        reference_dequantise_intra(slow, matrix, setup, slow_out);
        ASSERT_TRUE(std::equal(fast_out, fast_out + 64, slow_out));
        EXPECT_EQ(quantise_non_intra(coefficients, matrix, steps, setup, fast),
                  reference_quantise_non_intra(coefficients, matrix, steps, setup, slow));
        ASSERT_TRUE(std::equal(fast, fast + 64, slow));
        dequantise_non_intra(fast, matrix, setup, fast_out);
        reference_dequantise_non_intra(slow, matrix, setup, slow_out);
        ASSERT_TRUE(std::equal(fast_out, fast_out + 64, slow_out));

        // The fused intra requantisation, at every DC precision (and through the saturation
        // repair for the large blocks).
        QuantiserSetup dc_setup = setup;
        if (standard == VideoStandard::mpeg2) dc_setup.intra_dc_precision_bits = 8 + n % 3;
        reference_quantise_intra(coefficients, matrix, steps, dc_setup, slow);
        reference_dequantise_intra(slow, matrix, dc_setup, slow_out);
        float fused[64];
        requantise_intra(coefficients, matrix, steps, dc_setup, fused);
        for (int i = 0; i < 64; ++i) ASSERT_EQ(fused[i], static_cast<float>(slow_out[i])) << "coefficient " << i;
      }
    }
}

TEST(Quantiser, DcPrecisionScalesTheDcStep) {
  QuantiserSetup setup;
  setup.intra_dc_precision_bits = 10;
  const QuantiserSteps steps = make_quantiser_steps(kDefaultIntraMatrix, 8);
  float coefficients[64] = {};
  coefficients[0] = 1000.6f;
  std::int16_t levels[64], reconstructed[64];
  quantise_intra(coefficients, kDefaultIntraMatrix, steps, setup, levels);
  EXPECT_EQ(levels[0], 500);  // step 2 at 10 bits
  dequantise_intra(levels, kDefaultIntraMatrix, setup, reconstructed);
  EXPECT_EQ(reconstructed[0], 1000);
}

}  // namespace
}  // namespace r2m::codec

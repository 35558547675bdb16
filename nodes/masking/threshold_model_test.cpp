#include "nodes/masking/threshold_model.h"
#include "tests/reference_dct.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <vector>

namespace r2m::masking {
namespace {

// ---------------------------------------------------------------------------------------
// An independent double-precision transcription of ALGORITHMS.md §5, written straight from
// the formulas (no fast math, no tables, no separable transform), to hold the library to.

std::vector<double> forward_dct(const std::vector<double>& pixels) {
  std::vector<double> coefficients(64);
  r2m::testing::reference_forward_dct(pixels.data(), coefficients.data());
  return coefficients;
}

std::vector<double> inverse_dct(const std::vector<double>& coefficients) {
  std::vector<double> pixels(64);
  r2m::testing::reference_inverse_dct(coefficients.data(), pixels.data());
  return pixels;
}

double code_to_linear(double code, const image::ToneCurve& tone) {
  const double display = std::clamp((code - 16.0) / 219.0, 0.0, 1.0);
  return std::pow(display, static_cast<double>(tone.gamma)) / tone.exposure;
}

struct ReferenceBlock {
  double luminance_factor = 0.0;
  std::vector<double> masked = std::vector<double>(64);
  std::vector<double> distorted = std::vector<double>(64);
};

ReferenceBlock reference_block(const std::vector<double>& original, const std::vector<double>& masking,
                               double mean_dc, int qscale, int dc_precision_bits, DcQuantisation dc) {
  ReferenceBlock r;
  const double ratio = mean_dc > 0 ? masking[0] / mean_dc : 1.0;
  r.luminance_factor = std::pow(std::max(ratio, 1.0 / 64), 2.0 * 0.649);
  for (int i = 0; i < 64; ++i) {
    const double t = mpeg2_default_intra_matrix[i] * r.luminance_factor;
    r.masked[i] = i == 0 ? t : t * std::max(1.0, std::pow(std::fabs(masking[i] / t), 0.7));
  }
  const double step = qscale / 16.0;
  for (int i = 0; i < 64; ++i) {
    const double s = original[i] >= 0 ? 1.0 : -1.0;
    if (i == 0 && dc == DcQuantisation::intra_dc_step) {
      r.distorted[0] = original[0] + 0.5 * s * (8 >> (dc_precision_bits - 8)) * r.luminance_factor;
    } else if (std::fabs(original[i]) < 0.5 * mpeg2_default_intra_matrix[i] * step) {
      r.distorted[i] = 0.5 * s * step * 16.0;
    } else {
      r.distorted[i] = original[i] + 0.5 * s * step * r.masked[i];
    }
  }
  return r;
}

// ---------------------------------------------------------------------------------------
// Test frames: blocks of luma codes, their DCT, a simple MPEG-2-style intra quantisation for
// c~, and the renderer's Y taken as the exact inverse tone map of the codes.

using Pattern = std::function<double(int x, int y)>;

Pattern flat(double code) {
  return [=](int, int) { return code; };
}
Pattern vertical_edge(double left, double right) {
  return [=](int x, int) { return x < 4 ? left : right; };
}
Pattern texture(double mean, double amplitude, std::uint32_t seed) {
  return [=](int x, int y) {
    std::uint32_t h = seed ^ static_cast<std::uint32_t>(x * 73856093 ^ y * 19349663);
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    const double noise = static_cast<double>(h % 1000) / 999.0 * 2.0 - 1.0;
    return std::round(mean + amplitude * noise);
  };
}

struct TestFrame {
  LumaDct dct;
  std::vector<float> luminance;
};

TestFrame make_frame(int blocks_x, int blocks_y, const std::function<Pattern(int bx, int by)>& pattern_of,
                     int qscale, const image::ToneCurve& tone = {}) {
  TestFrame f;
  f.dct.width = blocks_x * 8;
  f.dct.height = blocks_y * 8;
  f.dct.quantiser_scale = qscale;
  f.dct.intra_matrix = mpeg2_default_intra_matrix;
  f.dct.original.resize(static_cast<std::size_t>(f.dct.width) * f.dct.height);
  f.dct.dequantized.resize(f.dct.original.size());
  f.luminance.resize(f.dct.original.size());
  for (int by = 0; by < blocks_y; ++by) {
    for (int bx = 0; bx < blocks_x; ++bx) {
      const Pattern pattern = pattern_of(bx, by);
      std::vector<double> pixels(64);
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) {
          pixels[y * 8 + x] = std::clamp(pattern(x, y), 0.0, 255.0);
          f.luminance[(by * 8 + y) * f.dct.width + bx * 8 + x] =
              static_cast<float>(code_to_linear(pixels[y * 8 + x], tone));
        }
      const std::vector<double> c = forward_dct(pixels);
      const std::size_t block = static_cast<std::size_t>(by) * blocks_x + bx;
      for (int i = 0; i < 64; ++i) {
        f.dct.original[block * 64 + i] = static_cast<float>(c[i]);
        const double step = i == 0 ? 8.0 : mpeg2_default_intra_matrix[i] * qscale / 16.0;
        f.dct.dequantized[block * 64 + i] = static_cast<float>(std::round(c[i] / step) * step);
      }
    }
  }
  return f;
}

std::vector<double> block_of(const std::vector<float>& coefficients, std::size_t block) {
  return std::vector<double>(coefficients.begin() + block * 64, coefficients.begin() + block * 64 + 64);
}

// Eq. 4 for the whole frame, from the reference blocks.
std::vector<double> reference_tolerance(const TestFrame& f, Strategy strategy, DcQuantisation dc,
                                        const image::ToneCurve& tone = {}) {
  const LumaDct& d = f.dct;
  const std::vector<float>& masking = strategy == Strategy::motion_compensated ? d.original : d.dequantized;
  const std::size_t blocks = masking.size() / 64;
  double mean = 0.0;
  for (std::size_t k = 0; k < blocks; ++k) mean += masking[k * 64];
  mean /= static_cast<double>(blocks);
  std::vector<double> e(f.luminance.size());
  for (int by = 0; by < d.blocks_y(); ++by)
    for (int bx = 0; bx < d.blocks_x(); ++bx) {
      const std::size_t k = static_cast<std::size_t>(by) * d.blocks_x() + bx;
      const std::vector<double> original = block_of(d.original, k);
      const ReferenceBlock r = reference_block(original, block_of(masking, k), mean, d.quantiser_scale,
                                               d.intra_dc_precision_bits, dc);
      const std::vector<double> distorted_pixels = inverse_dct(r.distorted);
      const std::vector<double> original_pixels = inverse_dct(original);
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) {
          const std::size_t p = static_cast<std::size_t>(by * 8 + y) * d.width + bx * 8 + x;
          const double change = std::fabs(code_to_linear(distorted_pixels[y * 8 + x], tone) -
                                          code_to_linear(original_pixels[y * 8 + x], tone));
          e[p] = std::max(0.02 * f.luminance[p], change);
        }
    }
  return e;
}

// The hand computations and the double reference follow ALGORITHMS.md §5 literally (sign(0) =
// +1), which is no longer the default reading: ask for it.
std::vector<float> library_tolerance(const TestFrame& f, Strategy strategy, DcQuantisation dc) {
  ThresholdParameters parameters;
  parameters.sign_of_zero = SignOfZero::positive;
  parameters.strategy = strategy;
  parameters.dc = dc;
  std::vector<float> e(f.luminance.size());
  ThresholdModel(parameters).compute(f.dct, f.luminance, f.dct.width, f.dct.height, e);
  return e;
}

// Float IDCT of codes up to 255 and the 1/32-code tone table keep the library within a few
// 1e-6 of white of the double reference; a wrong branch, sign or step is off by 1e-3 or more.
void expect_tolerance_matches(const std::vector<float>& actual, const std::vector<double>& expected) {
  ASSERT_EQ(actual.size(), expected.size());
  for (std::size_t p = 0; p < actual.size(); ++p)
    ASSERT_NEAR(actual[p], expected[p], 5e-6 + 2e-4 * expected[p]) << "pixel " << p;
}

// ---------------------------------------------------------------------------------------
// Hand-worked single values.

const QuantiserMatrix default_matrix = quantiser_matrix(mpeg2_default_intra_matrix);

TEST(LuminanceMasking, FollowsEquation1WithGammaTimesWatsonExponent) {
  ThresholdParameters p;  // γ = 2.0: exponent 1.298
  EXPECT_NEAR(luminance_masking_factor(512.0f, 1024.0f, p), 0.40668960, 1e-6);  // 0.5^1.298
  EXPECT_NEAR(luminance_masking_factor(2048.0f, 1024.0f, p), 2.45887773, 1e-5);  // 2^1.298
  EXPECT_FLOAT_EQ(luminance_masking_factor(1024.0f, 1024.0f, p), 1.0f);
  p.display_gamma = 1.0f;
  EXPECT_NEAR(luminance_masking_factor(512.0f, 1024.0f, p), std::pow(0.5, 0.649), 1e-6);
}

TEST(LuminanceMasking, BlackAndZeroBlocksStayPositiveAndFinite) {
  const ThresholdParameters p;
  const float floor_factor = std::pow(p.minimum_luminance_ratio, 1.298f);
  EXPECT_FLOAT_EQ(luminance_masking_factor(0.0f, 1024.0f, p), floor_factor);
  EXPECT_FLOAT_EQ(luminance_masking_factor(-3.0f, 1024.0f, p), floor_factor);
  EXPECT_FLOAT_EQ(luminance_masking_factor(0.0f, 0.0f, p), 1.0f);  // an all-zero frame
}

TEST(ContrastMasking, FollowsEquation2AndLeavesDcUnmasked) {
  std::array<float, 64> coefficients{};
  coefficients[0] = 1024.0f;  // DC far above t_00 = 8: must not be contrast-masked
  coefficients[2] = 100.0f;   // q = 19: m = 19 (100/19)^0.7 = 60.7611633
  coefficients[8] = -30.0f;   // q = 16: sign does not matter, m = 16 (30/16)^0.7 = 24.8439630
  coefficients[9] = 10.0f;    // q = 16 > 10: m = t
  std::array<float, 64> masked{};
  masked_thresholds(coefficients, 1.0f, default_matrix, 0.7f, masked);
  EXPECT_FLOAT_EQ(masked[0], 8.0f);
  EXPECT_NEAR(masked[2], 19.0 * std::pow(100.0 / 19.0, 0.7), 1e-4);
  EXPECT_NEAR(masked[2], 60.7611633, 1e-4);
  EXPECT_NEAR(masked[8], 24.8439630, 1e-4);
  EXPECT_FLOAT_EQ(masked[9], 16.0f);
  EXPECT_FLOAT_EQ(masked[63], 83.0f);
  // Luminance masking scales t before the contrast comparison: t_01 = 32 with factor 2.
  masked_thresholds(coefficients, 2.0f, default_matrix, 0.7f, masked);
  EXPECT_FLOAT_EQ(masked[0], 16.0f);
  EXPECT_NEAR(masked[8], 32.0f, 1e-5);  // 30 < 32: no elevation
}

LumaDct frame_header(int qscale) {
  LumaDct dct;
  dct.quantiser_scale = qscale;
  dct.intra_matrix = mpeg2_default_intra_matrix;
  return dct;
}

TEST(WorstCaseBlock, VanishingBranchAndSignRuleAtQscale16) {
  std::array<float, 64> c{};
  c[0] = 1024.0f;
  c[1] = 3.0f;    // |3| < 16/2: vanishes, ĉ = +1/2 * 1 * 16 = 8
  c[8] = -3.0f;   // vanishes with negative sign: -8
  c[9] = 0.0f;    // zero counts as positive: +8
  c[2] = 100.0f;  // stays: 100 + 60.7611633 / 2
  c[16] = -100.0f;
  c[3] = 11.0f;   // q = 22: exactly 1/2 q step -> not vanishing (strict <): 11 + 22/2
  c[4] = 12.99f;  // q = 26: 12.99 < 13 -> vanishes: 8
  std::array<float, 64> masked{};
  masked_thresholds(c, 1.0f, default_matrix, 0.7f, masked);
  std::array<float, 64> d{};
  const DistortionSteps steps = distortion_steps(frame_header(16), 16, DcQuantisation::intra_dc_step);
  EXPECT_FLOAT_EQ(steps.ac_step, 1.0f);
  EXPECT_FLOAT_EQ(steps.minimum_ac_entry, 16.0f);
  worst_case_block(c, masked, 1.0f, default_matrix, steps, d);
  EXPECT_FLOAT_EQ(d[1], 8.0f);
  EXPECT_FLOAT_EQ(d[8], -8.0f);
  EXPECT_FLOAT_EQ(d[9], 8.0f);
  EXPECT_FLOAT_EQ(d[63], 8.0f);
  EXPECT_NEAR(d[2], 130.3805817, 1e-4);
  EXPECT_NEAR(d[16], -130.3805817, 1e-4);
  EXPECT_FLOAT_EQ(d[3], 22.0f);
  EXPECT_FLOAT_EQ(d[4], 8.0f);
  EXPECT_FLOAT_EQ(d[0], 1028.0f);  // + 1/2 * intra DC step 8 * luminance factor 1
}

TEST(WorstCaseBlock, StepScalesWithQscale2And48) {
  std::array<float, 64> c{};
  c[0] = 1024.0f;
  c[1] = 0.9f;    // qscale 2: 1/2 * 16 * 0.125 = 1 -> vanishes: 1/2 * 0.125 * 16 = 1
  c[8] = -1.5f;   // stays: -1.5 - 1/2 * 0.125 * 16 = -2.5 (m = t since 1.5 < 16)
  std::array<float, 64> masked{};
  masked_thresholds(c, 1.0f, default_matrix, 0.7f, masked);
  std::array<float, 64> d{};
  worst_case_block(c, masked, 1.0f, default_matrix,
                   distortion_steps(frame_header(2), 2, DcQuantisation::intra_dc_step), d);
  EXPECT_FLOAT_EQ(d[1], 1.0f);
  EXPECT_FLOAT_EQ(d[8], -2.5f);
  EXPECT_FLOAT_EQ(d[9], 1.0f);
  EXPECT_FLOAT_EQ(d[0], 1028.0f);  // the intra DC step does not follow qscale

  c[1] = 20.0f;   // qscale 48: 20 < 1/2 * 16 * 3 = 24 -> vanishes: 1/2 * 3 * 16 = 24
  c[8] = -30.0f;  // stays: -30 - 1/2 * 3 * 24.8439630 = -67.2659444
  masked_thresholds(c, 1.0f, default_matrix, 0.7f, masked);
  worst_case_block(c, masked, 1.0f, default_matrix,
                   distortion_steps(frame_header(48), 48, DcQuantisation::intra_dc_step), d);
  EXPECT_FLOAT_EQ(d[1], 24.0f);
  EXPECT_NEAR(d[8], -67.2659444, 1e-4);
  EXPECT_FLOAT_EQ(d[9], 24.0f);
  EXPECT_FLOAT_EQ(d[0], 1028.0f);
}

TEST(WorstCaseBlock, SignlessZerosStayUnchanged) {
  std::array<float, 64> c{};
  c[0] = 1024.0f;
  c[1] = 0.3f;    // below 1/2: unchanged
  c[8] = -0.49f;  // unchanged
  c[9] = 0.5f;    // counts: vanishes at qscale 16 -> +8
  c[2] = 100.0f;  // unaffected: 100 + 60.7611633 / 2
  std::array<float, 64> masked{};
  masked_thresholds(c, 1.0f, default_matrix, 0.7f, masked);
  DistortionSteps steps = distortion_steps(frame_header(16), 16, DcQuantisation::intra_dc_step);
  steps.signless_below = 0.5f;
  std::array<float, 64> d{};
  worst_case_block(c, masked, 1.0f, default_matrix, steps, d);
  EXPECT_FLOAT_EQ(d[1], 0.3f);
  EXPECT_FLOAT_EQ(d[8], -0.49f);
  EXPECT_FLOAT_EQ(d[63], 0.0f);
  EXPECT_FLOAT_EQ(d[9], 8.0f);
  EXPECT_NEAR(d[2], 130.3805817, 1e-4);
  EXPECT_FLOAT_EQ(d[0], 1028.0f);
}

TEST(WorstCaseBlock, DcReadings) {
  std::array<float, 64> c{};
  c[0] = 1024.0f;
  std::array<float, 64> masked{};
  masked_thresholds(c, 0.5f, default_matrix, 0.7f, masked);
  std::array<float, 64> d{};
  LumaDct header = frame_header(48);
  worst_case_block(c, masked, 0.5f, default_matrix,
                   distortion_steps(header, 48, DcQuantisation::intra_dc_step), d);
  EXPECT_FLOAT_EQ(d[0], 1026.0f);  // 1024 + 1/2 * 8 * 0.5
  header.intra_dc_precision_bits = 10;  // intra_dc_mult 2
  worst_case_block(c, masked, 0.5f, default_matrix,
                   distortion_steps(header, 48, DcQuantisation::intra_dc_step), d);
  EXPECT_FLOAT_EQ(d[0], 1024.5f);
  // Literal Eq. 3: 1024 + 1/2 * 3 * m_00, m_00 = t_00 = 8 * 0.5.
  worst_case_block(c, masked, 0.5f, default_matrix,
                   distortion_steps(header, 48, DcQuantisation::as_ac), d);
  EXPECT_FLOAT_EQ(d[0], 1030.0f);
  // ... including its vanishing branch for a DC below 1/2 * 8 * 3.
  c[0] = 11.0f;
  worst_case_block(c, masked, 0.5f, default_matrix,
                   distortion_steps(header, 48, DcQuantisation::as_ac), d);
  EXPECT_FLOAT_EQ(d[0], 24.0f);
}

TEST(InverseDct, MatchesTheOrthonormalBasis) {
  std::array<float, 64> c{};
  std::array<float, 64> pixels{};
  c[0] = 1024.0f;
  inverse_dct_8x8(c, pixels);
  for (float v : pixels) EXPECT_NEAR(v, 128.0f, 1e-4);
  c = {};
  c[1] = 1.0f;  // u = 1: varies along x only, (1/sqrt 8)(1/2) cos((2x+1) pi / 16)
  inverse_dct_8x8(c, pixels);
  EXPECT_NEAR(pixels[0], 0.17337998, 1e-6);
  EXPECT_NEAR(pixels[7 * 8 + 0], 0.17337998, 1e-6);
  EXPECT_NEAR(pixels[7], -0.17337998, 1e-6);
  // Against the double reference for an arbitrary block.
  std::vector<double> reference(64);
  for (int i = 0; i < 64; ++i) reference[i] = c[i] = static_cast<float>(std::sin(i * 1.7) * 50.0 + (i == 0 ? 900 : 0));
  const std::vector<double> expected = inverse_dct(reference);
  inverse_dct_8x8(c, pixels);
  for (int i = 0; i < 64; ++i) EXPECT_NEAR(pixels[i], expected[i], 1e-4);
}

TEST(InverseToneMapping, BothEvaluationsMatchTheToneCurve) {
  for (const image::ToneCurve tone : {image::ToneCurve{}, image::ToneCurve{4.0f, 1.8f}, image::ToneCurve{0.5f, 2.6f}}) {
    const InverseToneMapping closed(tone);
    const InverseToneMapping table(tone, InverseToneMapping::Evaluation::table);
    EXPECT_TRUE(closed.uses_closed_form());
    EXPECT_FALSE(table.uses_closed_form());
    for (double code = -20.0; code <= 280.0; code += 0.0173) {
      const double expected = code_to_linear(code, tone);
      ASSERT_NEAR(table(static_cast<float>(code)), expected, 2e-7 / tone.exposure) << code;
      ASSERT_NEAR(closed(static_cast<float>(code)), expected, 2e-6 * expected + 1e-9) << code;
    }
    for (const InverseToneMapping* mapping : {&closed, &table}) {
      EXPECT_EQ((*mapping)(16.0f), 0.0f);
      EXPECT_EQ((*mapping)(3.0f), 0.0f);
      EXPECT_NEAR((*mapping)(235.0f), 1.0f / tone.exposure, 1e-6f / tone.exposure);
      EXPECT_EQ((*mapping)(250.0f), (*mapping)(235.0f));
    }
    // The block form is the scalar one, lane by lane.
    std::array<float, 64> codes{};
    std::array<float, 64> linear{};
    for (int i = 0; i < 64; ++i) codes[i] = 10.0f + 3.7f * i;
    for (const InverseToneMapping* mapping : {&closed, &table}) {
      mapping->convert(codes, linear);
      for (int i = 0; i < 64; ++i) EXPECT_EQ(linear[i], (*mapping)(codes[i])) << i;
    }
  }
}

TEST(Tolerance, FlatGreyBlockByHand) {
  // One 8x8 frame of code 128: c_00 = 1024 is the mean, so t = q; every AC coefficient is 0
  // and vanishes at qscale 16, becoming +8 (sign +1 for 0); DC becomes 1028. The inverse DCT
  // puts 183.3348 at pixel (0,0) (all 63 basis functions peak there), 112.2706 at (0,1) and
  // 127.0034 at (3,4). Y = (112/219)^2.2 = 0.2287192.
  // The coefficients are set exactly: a DCT computed in floating point leaves AC residues
  // of either sign around 1e-14, and the sign rule would follow them.
  TestFrame f = make_frame(1, 1, [](int, int) { return flat(128.0); }, 16);
  std::fill(f.dct.original.begin(), f.dct.original.end(), 0.0f);
  f.dct.original[0] = 1024.0f;
  const std::vector<float> e = library_tolerance(f, Strategy::motion_compensated, DcQuantisation::intra_dc_step);
  EXPECT_NEAR(e[0], 0.3245198, 2e-6);           // |(167.3348/219)^2.2 - Y|
  EXPECT_NEAR(e[1], 0.0647702, 2e-6);           // |(96.2706/219)^2.2 - Y|
  EXPECT_NEAR(e[3 * 8 + 4], 0.0045744, 2e-6);   // below the floor: 0.02 Y
}

TEST(Tolerance, FlatGreyBlockWithSignlessZerosByHand) {
  // As above, but zeros carry no sign: only DC moves, 1024 -> 1028, every pixel 128 -> 128.5;
  // |(112.5/219)^2.2 - (112/219)^2.2| = 0.0022524 is below the floor 0.02 Y = 0.0045744.
  TestFrame f = make_frame(1, 1, [](int, int) { return flat(128.0); }, 16);
  ThresholdParameters parameters;
  parameters.sign_of_zero = SignOfZero::none;
  std::vector<float> e(64);
  ThresholdModel(parameters).compute(f.dct, f.luminance, 8, 8, e);
  for (float value : e) EXPECT_NEAR(value, 0.0045744, 2e-6);
  parameters.relative_floor = 0.0f;
  ThresholdModel(parameters).compute(f.dct, f.luminance, 8, 8, e);
  for (float value : e) EXPECT_NEAR(value, 0.0022524, 2e-6);
}

// ---------------------------------------------------------------------------------------
// Single blocks of each kind against the double reference, on a 2x1 frame whose other block
// is mid-grey so that the mean DC and therefore luminance masking differ from 1.

struct BlockCase {
  const char* name;
  Pattern pattern;
};

TEST(Tolerance, FlatEdgeTextureDarkBrightAtQscale2And48MatchTheReference) {
  const std::vector<BlockCase> cases = {
      {"flat dark", flat(30.0)},
      {"flat bright", flat(210.0)},
      {"edge dark", vertical_edge(20.0, 60.0)},
      {"edge bright", vertical_edge(150.0, 230.0)},
      {"texture dark", texture(35.0, 15.0, 7u)},
      {"texture bright", texture(200.0, 30.0, 11u)},
  };
  for (const BlockCase& block : cases) {
    for (int qscale : {2, 48}) {
      const TestFrame f = make_frame(2, 1, [&](int bx, int) { return bx == 0 ? block.pattern : flat(120.0); }, qscale);
      for (Strategy strategy : {Strategy::motion_compensated, Strategy::quantization_dependent}) {
        for (DcQuantisation dc : {DcQuantisation::intra_dc_step, DcQuantisation::as_ac}) {
          SCOPED_TRACE(std::string(block.name) + " qscale " + std::to_string(qscale) +
                       (strategy == Strategy::motion_compensated ? " motion_compensated" : " quantization_dependent") +
                       (dc == DcQuantisation::as_ac ? " dc as_ac" : " dc intra step"));
          expect_tolerance_matches(library_tolerance(f, strategy, dc), reference_tolerance(f, strategy, dc));
        }
      }
      // Stage by stage for the test block, so a failure names the equation.
      const ThresholdModel model{ThresholdParameters{}};
      const double mean = model.mean_dc(f.dct);
      const std::vector<double> original = block_of(f.dct.original, 0);
      const ReferenceBlock r = reference_block(original, original, mean, qscale, 8, DcQuantisation::intra_dc_step);
      const std::span<const float, 64> c(f.dct.original.data(), 64);
      const float factor = luminance_masking_factor(c[0], static_cast<float>(mean), ThresholdParameters{});
      EXPECT_NEAR(factor, r.luminance_factor, 1e-6 * r.luminance_factor) << block.name;
      std::array<float, 64> masked{};
      std::array<float, 64> distorted{};
      masked_thresholds(c, factor, default_matrix, 0.7f, masked);
      worst_case_block(c, masked, factor, default_matrix,
                       distortion_steps(f.dct, qscale, DcQuantisation::intra_dc_step), distorted);
      for (int i = 0; i < 64; ++i) {
        EXPECT_NEAR(masked[i], r.masked[i], 1e-5 * r.masked[i]) << block.name << " m_" << i;
        EXPECT_NEAR(distorted[i], r.distorted[i], 1e-4 + 1e-6 * std::fabs(r.distorted[i])) << block.name << " c^_" << i;
      }
    }
  }
}

TEST(Tolerance, StrategiesDifferOnlyThroughTheMaskingCoefficients) {
  // The textured block at qscale 48: quantisation removes most of its AC energy, so masking
  // from c~ is weaker than from c, but a dequantised block equal to the original is identical.
  TestFrame f = make_frame(2, 1, [](int bx, int) { return bx == 0 ? texture(128.0, 60.0, 3u) : flat(90.0); }, 48);
  const std::vector<float> from_original = library_tolerance(f, Strategy::motion_compensated, DcQuantisation::intra_dc_step);
  const std::vector<float> from_quantised = library_tolerance(f, Strategy::quantization_dependent, DcQuantisation::intra_dc_step);
  EXPECT_NE(from_original, from_quantised);
  f.dct.dequantized = f.dct.original;
  EXPECT_EQ(library_tolerance(f, Strategy::quantization_dependent, DcQuantisation::intra_dc_step), from_original);
}

// ---------------------------------------------------------------------------------------
// Frames.

double mean_relative(const std::vector<float>& e, const std::vector<float>& luminance) {
  double sum = 0.0;
  int count = 0;
  for (std::size_t p = 0; p < e.size(); ++p)
    if (luminance[p] > 0.0f) {
      sum += e[p] / luminance[p];
      ++count;
    }
  return sum / count;
}

TEST(Tolerance, BlackWhiteAndZeroFramesAreFiniteAndNonNegative) {
  for (double code : {0.0, 16.0, 235.0, 255.0}) {
    for (int qscale : {1, 2, 48, 112}) {
      const TestFrame f = make_frame(4, 2, [&](int, int) { return flat(code); }, qscale);
      for (Strategy strategy : {Strategy::motion_compensated, Strategy::quantization_dependent})
        for (DcQuantisation dc : {DcQuantisation::intra_dc_step, DcQuantisation::as_ac}) {
          const std::vector<float> e = library_tolerance(f, strategy, dc);
          for (std::size_t p = 0; p < e.size(); ++p) {
            ASSERT_TRUE(std::isfinite(e[p])) << "code " << code << " qscale " << qscale << " pixel " << p;
            ASSERT_GE(e[p], 0.0f);
            ASSERT_GE(e[p], 0.02f * f.luminance[p] * (1 - 1e-6f));
          }
        }
    }
  }
}

TEST(Tolerance, MeanRelativeThresholdRisesWithQscaleOnATexturedFrame) {
  for (Strategy strategy : {Strategy::motion_compensated, Strategy::quantization_dependent}) {
    double previous = 0.0;
    for (int qscale : {2, 4, 8, 16, 32, 48, 62}) {
      const TestFrame f = make_frame(8, 8, [](int bx, int by) {
        const double base = 40.0 + 20.0 * bx + 5.0 * by;
        return (bx + by) % 3 == 0 ? texture(base, 25.0, static_cast<std::uint32_t>(bx * 31 + by)) :
               (bx + by) % 3 == 1 ? vertical_edge(base, base + 40.0) : flat(base);
      }, qscale);
      const double relative = mean_relative(library_tolerance(f, strategy, DcQuantisation::intra_dc_step), f.luminance);
      EXPECT_GT(relative, previous) << "qscale " << qscale;
      previous = relative;
    }
  }
}

TEST(Tolerance, PerMacroblockQscaleChangesOnlyItsMacroblock) {
  const TestFrame f = make_frame(4, 4, [](int bx, int by) { return texture(100.0 + 10 * bx, 30.0, bx + 4u * by); }, 16);
  const ThresholdModel model{ThresholdParameters{}};
  std::vector<float> uniform(f.luminance.size());
  std::vector<float> per_macroblock(f.luminance.size());
  model.compute(f.dct, f.luminance, 32, 32, uniform);
  std::vector<int> scales(4, 16);
  model.compute(f.dct, f.luminance, 32, 32, per_macroblock, scales);
  EXPECT_EQ(uniform, per_macroblock);
  scales[3] = 48;  // bottom-right macroblock: pixels x, y >= 16
  model.compute(f.dct, f.luminance, 32, 32, per_macroblock, scales);
  double inside_before = 0.0;
  double inside_after = 0.0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * 32 + x;
      if (x >= 16 && y >= 16) {
        inside_before += uniform[p];
        inside_after += per_macroblock[p];
      } else {
        ASSERT_EQ(uniform[p], per_macroblock[p]) << x << "," << y;
      }
    }
  EXPECT_GT(inside_after, inside_before);
}

TEST(Tolerance, SameBitsWhateverTheThreadCount) {
  const TestFrame f = make_frame(16, 16, [](int bx, int by) { return texture(60.0 + 8 * bx, 20.0 + by, bx * 17u + by); }, 16);
  const std::vector<float> parallel = library_tolerance(f, Strategy::motion_compensated, DcQuantisation::intra_dc_step);
  tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  EXPECT_EQ(library_tolerance(f, Strategy::motion_compensated, DcQuantisation::intra_dc_step), parallel);
}

TEST(Tolerance, RejectsInconsistentInput) {
  TestFrame f = make_frame(2, 2, [](int, int) { return flat(100.0); }, 16);
  const ThresholdModel model{ThresholdParameters{}};
  std::vector<float> e(f.luminance.size());
  std::vector<float> short_buffer(10);
  EXPECT_THROW(model.compute(f.dct, short_buffer, 16, 16, e), std::invalid_argument);
  EXPECT_THROW(model.compute(f.dct, f.luminance, 16, 16, short_buffer), std::invalid_argument);
  EXPECT_THROW(model.compute(f.dct, f.luminance, 24, 8, e), std::invalid_argument);  // wider than coded
  f.dct.quantiser_scale = 0;
  EXPECT_THROW(model.compute(f.dct, f.luminance, 16, 16, e), std::invalid_argument);
  f.dct.quantiser_scale = 16;
  f.dct.intra_matrix[5] = 0;
  EXPECT_THROW(model.compute(f.dct, f.luminance, 16, 16, e), std::invalid_argument);
}

TEST(Tolerance, DisplaySmallerThanTheCodedFrameIsTheCroppedResult) {
  // The encoder pads a 21x13 display to 24x16 (whole blocks here); the tolerance of the
  // displayed pixels must be what the full coded frame gives there.
  const TestFrame f = make_frame(3, 2, [](int bx, int by) { return texture(70.0 + 30 * bx, 25.0, bx + 3u * by); }, 16);
  const ThresholdModel model{ThresholdParameters{}};
  std::vector<float> full(f.luminance.size());
  model.compute(f.dct, f.luminance, 24, 16, full);
  const int width = 21;
  const int height = 13;
  std::vector<float> luminance(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) luminance[y * width + x] = f.luminance[y * 24 + x];
  std::vector<float> cropped(luminance.size(), -1.0f);
  model.compute(f.dct, luminance, width, height, cropped);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) ASSERT_EQ(cropped[y * width + x], full[y * 24 + x]) << x << "," << y;
}

// ---------------------------------------------------------------------------------------
// Eq. 5.

TEST(TemporalBlend, BlendsOnlyWhereTheCorrespondenceIsValid) {
  const std::vector<float> e = {0.1f, 0.2f, 0.3f, 0.4f};
  const std::vector<float> previous = {1.0f, 1.0f, 0.0f, 0.4f};
  const std::vector<std::uint8_t> valid = {1, 0, 1, 1};
  std::vector<float> out(4);
  temporal_blend(e, previous, valid, 0.5f, out);
  EXPECT_FLOAT_EQ(out[0], 0.55f);
  EXPECT_FLOAT_EQ(out[1], 0.2f);
  EXPECT_FLOAT_EQ(out[2], 0.15f);
  EXPECT_FLOAT_EQ(out[3], 0.4f);
  temporal_blend(e, previous, valid, 0.25f, out);
  EXPECT_FLOAT_EQ(out[0], 0.325f);
  temporal_blend(e, previous, {}, 0.5f, out);  // no mask: every pixel has a correspondence
  EXPECT_FLOAT_EQ(out[1], 0.6f);
  EXPECT_FLOAT_EQ(out[2], 0.15f);
  temporal_blend(e, {}, {}, 0.5f, out);  // frame 0: nothing to blend with
  EXPECT_EQ(out, e);
  EXPECT_THROW(temporal_blend(e, previous, valid, 1.5f, out), std::invalid_argument);
  EXPECT_THROW(temporal_blend(e, std::vector<float>(3), valid, 0.5f, out), std::invalid_argument);
}

TEST(CarryThreshold, RelaxesWhereTheCarryHoldsAndFallsBackToTheFloor) {
  const std::vector<float> carried = {0.10f, 0.10f, 0.001f, 0.30f};
  const std::vector<std::uint8_t> valid = {1, 0, 1, 1};
  const std::vector<float> luminance = {1.0f, 1.0f, 1.0f, 0.0f};
  std::vector<float> out(4);
  carry_threshold(carried, valid, luminance, 0.02f, 1.5f, out);
  EXPECT_FLOAT_EQ(out[0], 0.15f);   // 1.5 x 0.10
  EXPECT_FLOAT_EQ(out[1], 0.02f);   // no correspondence: 2 % of Y
  EXPECT_FLOAT_EQ(out[2], 0.02f);   // relaxed 0.0015 is below the floor
  EXPECT_FLOAT_EQ(out[3], 0.45f);   // black pixel: the floor is 0
  carry_threshold(carried, {}, luminance, 0.02f, 1.0f, out);
  EXPECT_FLOAT_EQ(out[1], 0.10f);
  EXPECT_THROW(carry_threshold(carried, valid, luminance, 0.02f, 0.5f, out), std::invalid_argument);
  EXPECT_THROW(carry_threshold(carried, valid, std::vector<float>(3), 0.02f, 1.0f, out), std::invalid_argument);
}

}  // namespace
}  // namespace r2m::masking

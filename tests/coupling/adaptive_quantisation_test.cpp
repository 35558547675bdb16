// Per-macroblock adaptive quantisation end to end through the encoder and a
// real decoder: the masking model picks every macroblock's quantiser_scale, the stream still
// decodes cleanly, the published LumaDct carries the scales the coder used, and at equal
// bitrate the perceptual error is spread more evenly over the macroblocks than with one
// qscale for the whole picture.
//
// "Perceptual error" of a macroblock: Watson's pooled visibility of the coding error, from the
// decoded picture. Per 8x8 luma block, d_ij = |ĉ_ij - c_ij| / m_ij with c the source's DCT, ĉ
// the decoded picture's, m_ij the masked threshold of Eq. 1-2 (from the source, t_00 for DC);
// pooled over the 64 coefficients and then over the macroblock's four blocks with Minkowski
// exponent 4. "Spread" is the standard deviation of log10 of that error over the macroblocks:
// uniform perceptual error means equal ratios, whatever the level.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "nodes/codec/dct.h"
#include "nodes/codec/mpeg_encoder.h"
#include "nodes/masking/adaptive_quantisation.h"
#include "nodes/masking/threshold_model.h"
#include "nodes/sink/video_decoder.h"

namespace r2m {
namespace {

constexpr int kSize = 128;
constexpr int kFrames = 3;

// Four kinds of macroblock, the ones masking tells apart: a dark smooth ramp, a bright smooth
// ramp, bright strong texture, dark fine texture; a hard edge crosses the middle.
std::shared_ptr<image::YuvFrame> test_picture(int frame) {
  auto picture = std::make_shared<image::YuvFrame>(kSize, kSize);
  std::mt19937 random(1234u + static_cast<unsigned>(frame));
  std::uniform_real_distribution<float> noise(-1.0f, 1.0f);
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      const bool left = x < kSize / 2, top = y < kSize / 2;
      float value = 0;
      if (top && left) value = 24.0f + 0.15f * x + 0.1f * y;
      else if (top) value = 190.0f + 0.2f * (x - kSize / 2) - 0.1f * y;
      else if (left) value = 140.0f + 55.0f * noise(random) + 30.0f * std::sin(0.9f * x);
      else value = 45.0f + 12.0f * noise(random);
      if (std::abs(y - kSize / 2) < 2) value = 220.0f;
      picture->y[static_cast<std::size_t>(y) * kSize + x] = static_cast<std::uint8_t>(std::clamp(value, 16.0f, 235.0f));
    }
  std::fill(picture->cb.begin(), picture->cb.end(), 128);
  std::fill(picture->cr.begin(), picture->cr.end(), 128);
  return picture;
}

struct CodedRun {
  std::int64_t bits = 0;
  std::vector<std::int64_t> picture_bits;  // coded order = display order (intra only)
  std::vector<std::shared_ptr<const masking::LumaDct>> dcts;
  std::vector<image::YuvFrame> decoded;
};

// qscale, or under CBR (bit_rate > 0) the starting qscale.
CodedRun code(int qscale, bool adaptive, const std::filesystem::path& file, std::int64_t bit_rate = 0,
              int frames = kFrames) {
  codec::EncoderSettings settings;
  settings.width = settings.height = kSize;
  settings.qscale = qscale;
  if (bit_rate > 0) {
    settings.rate_control = codec::RateControlMode::constant_bitrate;
    settings.bit_rate = bit_rate;
  }
  settings.gop_size = 1;  // intra: the quantiser alone decides the error
  settings.anchor_distance = 1;
  if (adaptive) {
    settings.macroblock_multipliers = [](const masking::LumaDct& dct) {
      return masking::macroblock_qscale_multipliers(dct, masking::ThresholdParameters{},
                                                       masking::AdaptiveQuantisation{});
    };
  }
  codec::MpegEncoder encoder(settings);
  CodedRun run;
  std::ofstream out(file, std::ios::binary);
  const auto write = [&](const codec::PushResult& result) {
    for (const auto& picture : result.pictures) {
      out.write(reinterpret_cast<const char*>(picture.bytes.data()), static_cast<std::streamsize>(picture.bytes.size()));
      run.bits += static_cast<std::int64_t>(picture.bytes.size()) * 8;
      run.picture_bits.push_back(static_cast<std::int64_t>(picture.bytes.size()) * 8);
    }
    out.write(reinterpret_cast<const char*>(result.end_of_sequence.data()),
              static_cast<std::streamsize>(result.end_of_sequence.size()));
  };
  for (int frame = 0; frame < frames; ++frame) {
    const codec::PushResult result = encoder.push(frame, test_picture(frame), nullptr);
    run.dcts.push_back(result.luma_dct);
    write(result);
  }
  write(encoder.flush());
  out.close();
  run.decoded = sink::decode_video_file(file.string());
  return run;
}

// Pooled perceptual error of every macroblock of one frame (see the file comment).
std::vector<double> macroblock_errors(const image::YuvFrame& source, const image::YuvFrame& decoded) {
  const int blocks_x = kSize / 8;
  std::vector<float> original(static_cast<std::size_t>(blocks_x) * blocks_x * 64);
  std::vector<float> coded(original.size());
  double mean_dc = 0;
  for (int by = 0; by < blocks_x; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      const std::size_t offset = (static_cast<std::size_t>(by) * blocks_x + bx) * 64;
      codec::forward_dct(source.y.data() + (by * 8) * kSize + bx * 8, kSize, original.data() + offset);
      codec::forward_dct(decoded.y.data() + (by * 8) * kSize + bx * 8, kSize, coded.data() + offset);
      mean_dc += original[offset];
    }
  mean_dc /= blocks_x * blocks_x;
  const masking::ThresholdParameters parameters;
  const masking::QuantiserMatrix matrix = masking::quantiser_matrix(masking::mpeg2_default_intra_matrix);
  const int macroblocks_x = kSize / 16;
  std::vector<double> pooled(static_cast<std::size_t>(macroblocks_x) * macroblocks_x, 0.0);
  std::array<float, 64> masked{};
  for (int by = 0; by < blocks_x; ++by)
    for (int bx = 0; bx < blocks_x; ++bx) {
      const std::size_t offset = (static_cast<std::size_t>(by) * blocks_x + bx) * 64;
      const std::span<const float, 64> c(original.data() + offset, 64);
      const float factor = masking::luminance_masking_factor(c[0], static_cast<float>(mean_dc), parameters);
      masking::masked_thresholds(c, factor, matrix, parameters.contrast_masking_exponent, masked);
      double sum = 0;
      for (int i = 0; i < 64; ++i) sum += std::pow(std::abs(coded[offset + i] - c[i]) / masked[i], 4.0);
      pooled[static_cast<std::size_t>(by / 2) * macroblocks_x + bx / 2] += sum;
    }
  for (double& value : pooled) value = std::pow(value, 0.25);
  return pooled;
}

double log_spread(const std::vector<double>& errors) {
  double sum = 0, squares = 0;
  for (double error : errors) {
    const double value = std::log10(std::max(error, 1e-6));
    sum += value;
    squares += value * value;
  }
  const double n = static_cast<double>(errors.size());
  return std::sqrt(std::max(0.0, squares / n - (sum / n) * (sum / n)));
}

double run_spread(const CodedRun& run, int first_frame = 0) {
  std::vector<double> all;
  for (int frame = first_frame; frame < static_cast<int>(run.decoded.size()); ++frame) {
    const std::vector<double> errors = macroblock_errors(*test_picture(frame), run.decoded[frame]);
    all.insert(all.end(), errors.begin(), errors.end());
  }
  return log_spread(all);
}

class AdaptiveQuantisation : public ::testing::Test {
 protected:
  std::filesystem::path file(const std::string& name) const {
    return std::filesystem::temp_directory_path() / ("r2m-coupling-aq-" + std::to_string(::getpid()) + "-" + name + ".m2v");
  }
  void TearDown() override {
    for (const auto& path : written_) std::filesystem::remove(path);
  }
  CodedRun coded(int qscale, bool adaptive, std::int64_t bit_rate = 0, int frames = kFrames) {
    written_.push_back(file(std::to_string(qscale) + (adaptive ? "a" : "u") + std::to_string(bit_rate)));
    return code(qscale, adaptive, written_.back(), bit_rate, frames);
  }
  std::vector<std::filesystem::path> written_;
};

TEST_F(AdaptiveQuantisation, StreamDecodesAndDctCarriesTheScalesUsed) {
  const CodedRun run = coded(16, true);
  ASSERT_EQ(static_cast<int>(run.decoded.size()), kFrames);
  for (const auto& dct : run.dcts) {
    ASSERT_TRUE(dct);
    ASSERT_EQ(dct->macroblock_quantiser_scale.size(), static_cast<std::size_t>((kSize / 16) * (kSize / 16)));
    int smallest = 1000, largest = 0;
    for (int scale : dct->macroblock_quantiser_scale) {
      smallest = std::min(smallest, scale);
      largest = std::max(largest, scale);
      EXPECT_EQ(scale % 2, 0) << "linear quantiser_scale must be even";
    }
    // The content has masked and unmasked macroblocks: the scales must actually differ.
    EXPECT_LT(smallest, 16);
    EXPECT_GT(largest, 16);
    EXPECT_EQ(dct->picture_type, 'I');
    // c~ is requantised at each macroblock's own scale: within a step of c there, and in the
    // coarsest macroblocks further from c than the finest scale's step would allow.
    const int blocks_x = dct->blocks_x();
    bool coarse_error_seen = false;
    for (int by = 0; by < dct->blocks_y(); ++by)
      for (int bx = 0; bx < blocks_x; ++bx) {
        const int scale = dct->macroblock_quantiser_scale[(by / 2) * (kSize / 16) + bx / 2];
        const std::size_t offset = (static_cast<std::size_t>(by) * blocks_x + bx) * 64;
        for (int i = 1; i < 64; ++i) {
          const float error = std::abs(dct->dequantized[offset + i] - dct->original[offset + i]);
          const float entry = masking::mpeg2_default_intra_matrix[i];
          EXPECT_LE(error, entry * scale / 16.0f + 1.0f);
          if (scale == largest && error > entry * smallest / 16.0f + 1.0f) coarse_error_seen = true;
        }
      }
    EXPECT_TRUE(coarse_error_seen);
  }
  // The same frames without the hook keep one scale and no per-macroblock list.
  const CodedRun uniform = coded(16, false);
  for (const auto& dct : uniform.dcts) EXPECT_TRUE(dct->macroblock_quantiser_scale.empty());
}

// What dct_threshold does with the published DCT: Eq. 3 at each macroblock's own scale. Finer
// macroblocks tolerate less than at the picture's scale, coarser ones more.
TEST_F(AdaptiveQuantisation, ThresholdModelFollowsTheMacroblockScales) {
  const CodedRun run = coded(16, true);
  const masking::LumaDct& dct = *run.dcts.front();
  const auto source = test_picture(0);
  masking::ThresholdParameters parameters;
  std::vector<float> luminance(static_cast<std::size_t>(kSize) * kSize);
  for (std::size_t i = 0; i < luminance.size(); ++i) luminance[i] = parameters.tone.luma_code_to_linear(source->y[i]);
  const masking::ThresholdModel model(parameters);
  std::vector<float> adapted(luminance.size()), uniform(luminance.size());
  model.compute(dct, luminance, kSize, kSize, adapted, dct.macroblock_quantiser_scale);
  const std::vector<int> everywhere(dct.macroblock_quantiser_scale.size(), 16);
  model.compute(dct, luminance, kSize, kSize, uniform, everywhere);
  int finer_lower = 0, finer = 0, coarser_higher = 0, coarser = 0;
  for (int my = 0; my < kSize / 16; ++my)
    for (int mx = 0; mx < kSize / 16; ++mx) {
      const int scale = dct.macroblock_quantiser_scale[my * (kSize / 16) + mx];
      double adapted_sum = 0, uniform_sum = 0;
      for (int y = my * 16; y < my * 16 + 16; ++y)
        for (int x = mx * 16; x < mx * 16 + 16; ++x) {
          adapted_sum += adapted[static_cast<std::size_t>(y) * kSize + x];
          uniform_sum += uniform[static_cast<std::size_t>(y) * kSize + x];
        }
      if (scale < 16) ++finer, finer_lower += adapted_sum < uniform_sum;
      if (scale > 16) ++coarser, coarser_higher += adapted_sum > uniform_sum;
    }
  ASSERT_GT(finer, 0);
  ASSERT_GT(coarser, 0);
  // The 2 % floor can hold a macroblock's tolerance where it is whatever the step.
  EXPECT_GE(finer_lower, finer * 3 / 4);
  EXPECT_GE(coarser_higher, coarser * 3 / 4);
}

TEST_F(AdaptiveQuantisation, PerceptualErrorIsMoreUniformAtEqualBitrate) {
  const CodedRun adaptive = coded(16, true);
  const double adaptive_spread = run_spread(adaptive);
  // Equal bitrate by matched qscale: the uniform-qscale codings just finer and just coarser
  // in bits than the adaptive one bracket it; adaptive must beat both.
  int finer = 0, coarser = 0;
  std::int64_t finer_bits = 0, coarser_bits = 0;
  double finer_spread = 0, coarser_spread = 0;
  for (int qscale = 2; qscale <= 62; qscale += 2) {
    const CodedRun uniform = coded(qscale, false);
    if (uniform.bits >= adaptive.bits) {
      finer = qscale, finer_bits = uniform.bits, finer_spread = run_spread(uniform);
    } else {
      coarser = qscale, coarser_bits = uniform.bits, coarser_spread = run_spread(uniform);
      break;
    }
  }
  std::printf("adaptive (base qscale 16): %lld bits, log10 spread %.3f\n", static_cast<long long>(adaptive.bits),
              adaptive_spread);
  std::printf("uniform qscale %d: %lld bits, spread %.3f; qscale %d: %lld bits, spread %.3f\n", finer,
              static_cast<long long>(finer_bits), finer_spread, coarser, static_cast<long long>(coarser_bits),
              coarser_spread);
  ASSERT_GT(finer, 0);
  ASSERT_GT(coarser, 0);
  EXPECT_LT(adaptive_spread, finer_spread);
  EXPECT_LT(adaptive_spread, coarser_spread);
}

// The same under CBR: the rate control holds both streams to one bitrate (the adaptive map is
// rescaled around the picture qscale it picks); the first third, where it settles, is left out.
TEST_F(AdaptiveQuantisation, PerceptualErrorIsMoreUniformUnderConstantBitrate) {
  constexpr int frames = 30;
  constexpr int settled = 10;
  constexpr std::int64_t bit_rate = 400'000;  // about qscale 16 here: room to adapt both ways
  const CodedRun adaptive = coded(16, true, bit_rate, frames);
  const CodedRun uniform = coded(16, false, bit_rate, frames);
  ASSERT_EQ(static_cast<int>(adaptive.decoded.size()), frames);
  ASSERT_EQ(static_cast<int>(uniform.decoded.size()), frames);
  const auto settled_bits = [](const CodedRun& run) {
    std::int64_t bits = 0;
    for (std::size_t i = settled; i < run.picture_bits.size(); ++i) bits += run.picture_bits[i];
    return static_cast<double>(bits);
  };
  const double adaptive_spread = run_spread(adaptive, settled);
  const double uniform_spread = run_spread(uniform, settled);
  std::printf("CBR %lld bit/s, frames %d..%d: adaptive %.0f bits, spread %.3f; uniform %.0f bits, spread %.3f\n",
              static_cast<long long>(bit_rate), settled, frames - 1, settled_bits(adaptive), adaptive_spread,
              settled_bits(uniform), uniform_spread);
  EXPECT_NEAR(settled_bits(adaptive) / settled_bits(uniform), 1.0, 0.1);
  EXPECT_LT(adaptive_spread, uniform_spread);
}

}  // namespace
}  // namespace r2m

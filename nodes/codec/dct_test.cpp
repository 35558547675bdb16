#include "nodes/codec/dct.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "tests/reference_dct.h"

namespace r2m::codec {
namespace {

// IEEE 1180-1990's random number generator, so the test blocks are the standard's.
class Ieee1180Random {
 public:
  explicit Ieee1180Random(std::uint32_t seed) : state_(seed) {}
  long next(long low, long high) {
    state_ = state_ * 1103515245u + 12345u;
    const double x = static_cast<double>(state_ & 0x7FFFFFFEu) / 2147483647.0 * (high - low + 1);
    return static_cast<long>(x) + low;
  }

 private:
  std::uint32_t state_;
};

struct AccuracyResult {
  int peak_error = 0;
  double worst_pixel_mse = 0, overall_mse = 0;
  double worst_pixel_mean = 0, overall_mean = 0;
};

AccuracyResult run_ieee1180(long low, long high, int sign, int blocks) {
  Ieee1180Random random(1);
  double sum_error[64] = {}, sum_squared[64] = {};
  int peak = 0;
  for (int n = 0; n < blocks; ++n) {
    double samples[64], coefficients[64], reference[64];
    for (double& value : samples) value = static_cast<double>(random.next(-low, high) * sign);
    r2m::testing::reference_forward_dct(samples, coefficients);
    std::int16_t block[64];
    double rounded[64];
    for (int i = 0; i < 64; ++i) {
      rounded[i] = std::clamp(std::nearbyint(coefficients[i]), -2048.0, 2047.0);
      block[i] = static_cast<std::int16_t>(rounded[i]);
    }
    r2m::testing::reference_inverse_dct(rounded, reference);
    inverse_dct(block);
    for (int i = 0; i < 64; ++i) {
      const int expected = static_cast<int>(std::clamp(std::nearbyint(reference[i]), -256.0, 255.0));
      const int actual = std::clamp<int>(block[i], -256, 255);
      const int error = actual - expected;
      peak = std::max(peak, std::abs(error));
      sum_error[i] += error;
      sum_squared[i] += error * error;
    }
  }
  AccuracyResult result;
  result.peak_error = peak;
  double total_error = 0, total_squared = 0;
  for (int i = 0; i < 64; ++i) {
    result.worst_pixel_mse = std::max(result.worst_pixel_mse, sum_squared[i] / blocks);
    result.worst_pixel_mean = std::max(result.worst_pixel_mean, std::abs(sum_error[i]) / blocks);
    total_error += sum_error[i];
    total_squared += sum_squared[i];
  }
  result.overall_mse = total_squared / (64.0 * blocks);
  result.overall_mean = std::abs(total_error) / (64.0 * blocks);
  return result;
}

// IEEE 1180 limits; the standard runs 10000 blocks per case, R2M_FULL_IEEE1180=1 does too.
TEST(Dct, InverseMeetsIeee1180Accuracy) {
  const int blocks = std::getenv("R2M_FULL_IEEE1180") ? 10000 : 2000;
  const long ranges[][2] = {{256, 255}, {5, 5}, {300, 300}};
  for (const auto& range : ranges)
    for (int sign : {1, -1}) {
      const AccuracyResult r = run_ieee1180(range[0], range[1], sign, blocks);
      SCOPED_TRACE("range -" + std::to_string(range[0]) + ".." + std::to_string(range[1]) + " sign " + std::to_string(sign));
      std::printf("IEEE 1180 -%ld..%ld sign %+d, %d blocks: peak %d, pixel mse %.4f, mse %.4f, pixel mean %.4f, mean %.5f\n",
                  range[0], range[1], sign, blocks, r.peak_error, r.worst_pixel_mse, r.overall_mse, r.worst_pixel_mean,
                  r.overall_mean);
      EXPECT_LE(r.peak_error, 1);
      EXPECT_LE(r.worst_pixel_mse, 0.06);
      EXPECT_LE(r.overall_mse, 0.02);
      EXPECT_LE(r.worst_pixel_mean, 0.015);
      EXPECT_LE(r.overall_mean, 0.0015);
    }
}

TEST(Dct, InverseOfZeroBlockIsZero) {
  std::int16_t block[64] = {};
  inverse_dct(block);
  for (std::int16_t value : block) EXPECT_EQ(value, 0);
}

TEST(Dct, ForwardMatchesDoublePrecisionReference) {
  std::mt19937 random(7);
  std::uniform_int_distribution<int> sample(0, 255);
  for (int n = 0; n < 200; ++n) {
    std::uint8_t pixels[64];
    double samples[64], expected[64];
    for (int i = 0; i < 64; ++i) samples[i] = pixels[i] = static_cast<std::uint8_t>(sample(random));
    r2m::testing::reference_forward_dct(samples, expected);
    float actual[64];
    forward_dct(pixels, 8, actual);
    for (int i = 0; i < 64; ++i) EXPECT_NEAR(actual[i], expected[i], 2e-3);
    double mean = 0;
    for (double s : samples) mean += s / 64;
    EXPECT_NEAR(actual[0], 8 * mean, 2e-3);  // DC = 8 x mean, as LumaDct documents
  }
}

TEST(Dct, PairIsTwoSingleTransformsBitForBit) {
  std::mt19937 random(11);
  std::uniform_int_distribution<int> sample(0, 255);
  constexpr int kStride = 40;  // not 16: the pair reads rows of a wider plane
  for (int n = 0; n < 200; ++n) {
    std::uint8_t pixels[8 * kStride];
    // Smooth, noisy and saturated blocks: the sums differ in magnitude and rounding.
    for (int i = 0; i < 8 * kStride; ++i)
      pixels[i] = static_cast<std::uint8_t>(n % 3 == 0 ? sample(random) : n % 3 == 1 ? (i % kStride) * 6 + n : 255);
    alignas(32) float left[64], right[64], expected_left[64], expected_right[64];
    forward_dct_pair(pixels + 3, kStride, left, right);
    forward_dct(pixels + 3, kStride, expected_left);
    forward_dct(pixels + 11, kStride, expected_right);
    for (int i = 0; i < 64; ++i) {
      ASSERT_EQ(left[i], expected_left[i]) << "block " << n << " coefficient " << i;
      ASSERT_EQ(right[i], expected_right[i]) << "block " << n << " coefficient " << i;
    }
  }
}

TEST(Dct, PutAndAddAreTheClippedInverse) {
  std::mt19937 random(11);
  std::uniform_int_distribution<int> coefficient(-300, 300);
  for (int n = 0; n < 200; ++n) {
    std::int16_t block[64] = {};
    for (int i = 0; i < 1 + n % 10; ++i) block[random() % 64] = static_cast<std::int16_t>(coefficient(random));
    std::int16_t plain[64], for_put[64], for_add[64];
    std::copy(block, block + 64, plain);
    std::copy(block, block + 64, for_put);
    std::copy(block, block + 64, for_add);
    inverse_dct(plain);
    std::uint8_t put[64], add[64];
    inverse_dct_put(for_put, put, 8);
    for (int i = 0; i < 64; ++i) add[i] = static_cast<std::uint8_t>(i * 4);
    inverse_dct_add(for_add, add, 8);
    for (int i = 0; i < 64; ++i) {
      EXPECT_EQ(put[i], std::clamp<int>(plain[i], 0, 255));
      EXPECT_EQ(add[i], std::clamp<int>(i * 4 + plain[i], 0, 255));
    }
  }
}

TEST(Dct, DcOnlyRowsFollowTheDecoderShortcut) {
  // With only DC set, each row is DC * 8 (the decoder's shortcut), then the columns run the
  // full formula: a large DC shows whether the shortcut was taken.
  std::int16_t block[64] = {};
  block[0] = 2040;
  inverse_dct(block);
  const int column_input = 2040 * 8;
  const int expected = (16383 * (column_input + ((1 << 19) / 16383))) >> 20;
  for (std::int16_t value : block) EXPECT_EQ(value, expected);
}

TEST(Dct, VectorisedInverseEqualsTheScalarIntegerOne) {
  // Sparse blocks (rows that take the DC shortcut beside rows that do not), dense ones and
  // the saturation extremes: every output must be the scalar decoder arithmetic's, bit for bit.
  std::mt19937 random(5);
  std::uniform_int_distribution<int> coefficient(-2048, 2047);
  for (int n = 0; n < 3000; ++n) {
    std::int16_t block[64] = {};
    const int set = n % 3 == 0 ? 64 : 1 + n % 12;
    for (int i = 0; i < set; ++i) {
      const int position = set == 64 ? i : static_cast<int>(random() % 64);
      const int value = n % 7 == 0 ? (random() % 2 ? 2047 : -2048) : coefficient(random) >> (n % 5);
      block[position] = static_cast<std::int16_t>(value);
    }
    std::int16_t expected[64], actual[64], for_put[64], for_add[64];
    std::copy(block, block + 64, expected);
    std::copy(block, block + 64, actual);
    std::copy(block, block + 64, for_put);
    std::copy(block, block + 64, for_add);
    reference_integer_inverse_dct(expected);
    inverse_dct(actual);
    std::uint8_t put[64], add[64];
    inverse_dct_put(for_put, put, 8);
    for (int i = 0; i < 64; ++i) add[i] = static_cast<std::uint8_t>(random() % 256);
    std::uint8_t prediction[64];
    std::copy(add, add + 64, prediction);
    inverse_dct_add(for_add, add, 8);
    for (int i = 0; i < 64; ++i) {
      ASSERT_EQ(actual[i], expected[i]) << "block " << n << " sample " << i;
      ASSERT_EQ(put[i], std::clamp<int>(expected[i], 0, 255)) << "block " << n;
      ASSERT_EQ(add[i], std::clamp<int>(prediction[i] + expected[i], 0, 255)) << "block " << n;
    }
  }
}

}  // namespace
}  // namespace r2m::codec

#include "nodes/masking/fast_math.h"

#include <gtest/gtest.h>

#include <cmath>

namespace r2m::masking {
namespace {

// Relative error against std:: in double, sampled densely and log-uniformly: a polynomial
// mistake or a mis-handled exponent range shows up as errors of 1e-3 or worse.
TEST(FastMath, Log2IsAccurateOverTheNormalRange) {
  double worst = 0.0;
  for (double exponent = -120.0; exponent <= 120.0; exponent += 0.0137) {
    const float x = static_cast<float>(std::exp2(exponent));
    const double exact = std::log2(static_cast<double>(x));
    const double error = std::fabs(fast_log2(x) - exact) / std::fmax(std::fabs(exact), 1.0);
    worst = std::fmax(worst, error);
  }
  EXPECT_LT(worst, 5e-7);
  EXPECT_EQ(fast_log2(1.0f), 0.0f);
  EXPECT_EQ(fast_log2(8.0f), 3.0f);
}

TEST(FastMath, Exp2IsAccurateAndClampsToNormalFloats) {
  double worst = 0.0;
  for (double y = -125.0; y <= 126.0; y += 0.00731) {
    const double exact = std::exp2(static_cast<double>(static_cast<float>(y)));
    worst = std::fmax(worst, std::fabs(fast_exp2(static_cast<float>(y)) - exact) / exact);
  }
  EXPECT_LT(worst, 5e-7);
  EXPECT_EQ(fast_exp2(0.0f), 1.0f);
  EXPECT_TRUE(std::isfinite(fast_exp2(1000.0f)));
  EXPECT_GT(fast_exp2(-1000.0f), 0.0f);
}

TEST(FastMath, PowMatchesTheContrastMaskingRange) {
  // Eq. 2 raises |c/t| >= 1 to 0.7; |c/t| reaches ~1e6 for bright edges in black-floored blocks.
  double worst = 0.0;
  for (double exponent = 0.0; exponent <= 20.0; exponent += 0.00093) {
    const float x = static_cast<float>(std::exp2(exponent));
    const double exact = std::pow(static_cast<double>(x), 0.7);
    worst = std::fmax(worst, std::fabs(fast_pow(x, 0.7f) - exact) / exact);
  }
  EXPECT_LT(worst, 2e-6);
  EXPECT_EQ(fast_pow(1.0f, 0.7f), 1.0f);
}

}  // namespace
}  // namespace r2m::masking

// The true-error measure (Gaussian blur of both luminances, then the relative difference over
// the lit pixels) on synthetic images whose answers are known in closed form.
#include "app/compare/measurement.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include <gtest/gtest.h>

namespace r2m::app {
namespace {

constexpr int w = 20, h = 12;  // 240 pixels

std::vector<float> image(const std::function<float(int x, int y)>& value, int width = w, int height = h) {
  std::vector<float> pixels;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) pixels.push_back(value(x, y));
  return pixels;
}

// Sum of the 1-D kernel's weights for sigma 1.5 (radius 5), and of their squares.
double kernel_sum(int power) {
  double sum = 0;
  for (int k = -5; k <= 5; ++k) sum += std::pow(std::exp(-0.5 * (k / 1.5) * (k / 1.5)), power);
  return sum;
}

struct Case {
  const char* name;
  std::function<float(int, int)> image, reference;
  double sigma;
  double p50, p99, max, mean;
  std::size_t lit;
};

TEST(TrueError, KnownAnswers) {
  const auto one = [](int, int) { return 1.0f; };
  const Case cases[] = {
      // A uniform 10 % excess stays 10 % under any blur (the border renormalises its weights).
      {"uniform excess", [](int, int) { return 1.1f; }, one, 1.5, 0.1, 0.1, 0.1, 0.1, 240},
      {"uniform deficit", [](int, int) { return 0.5f; }, [](int, int) { return 2.0f; }, 1.5, 0.75, 0.75, 0.75, -0.75,
       240},
      // Unblurred, one pixel of 240 twice as bright: p99 is the 238th of the sorted 240, still 0.
      {"one outlier, sigma 0", [](int x, int y) { return x == 3 && y == 4 ? 2.0f : 1.0f; }, one, 0.0, 0.0, 0.0, 1.0,
       1.0 / 240, 240},
      // Blurred, the outlier spreads: its centre's excess is the kernel's centre weight, 1 / W^2
      // (the mean is not checked: pixels near the border renormalise their weights).
      {"one outlier, blurred", [](int x, int y) { return x == 10 && y == 6 ? 2.0f : 1.0f; }, one, 1.5, std::nan(""),
       std::nan(""), 1 / (kernel_sum(1) * kernel_sum(1)), std::nan(""), 240},
      // The left half dark in the reference (below lit_share of its mean) is left out; the lit
      // right half is 20 % too bright, however bright the unlit half of the image.
      {"unlit half", [](int x, int) { return x < 10 ? 5.0f : 1.2f; }, [](int x, int) { return x < 10 ? 0.0f : 1.0f; },
       0.0, 0.2, 0.2, 0.2, 0.2, 120},
      // Brighter and darker by the same share: the mean is not their absolute value.
      {"halves", [](int x, int) { return x < 10 ? 0.9f : 1.1f; }, one, 0.0, 0.1, 0.1, 0.1, 0.0, 240},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const RelativeErrorMap map = relative_error_map(image(c.image), image(c.reference), w, h, c.sigma);
    const RelativeErrorSummary summary = summarise_relative_errors({map});
    EXPECT_EQ(summary.pixels, c.lit);
    if (std::isfinite(c.p50)) EXPECT_NEAR(summary.p50, c.p50, 1e-6);
    if (std::isfinite(c.p99)) EXPECT_NEAR(summary.p99, c.p99, 1e-6);
    EXPECT_NEAR(summary.max, c.max, 1e-6);
    if (std::isfinite(c.mean)) EXPECT_NEAR(summary.mean, c.mean, 1e-6);
  }
}

TEST(TrueError, BrighterAndDarkerShares) {
  // 20 pixels 30 % too bright, 10 pixels 30 % too dark, the rest exact (sigma 0).
  const auto value = [](int x, int y) { return y == 0 ? 1.3f : y == 1 && x < 10 ? 0.7f : 1.0f; };
  const RelativeErrorSummary summary =
      summarise_relative_errors({relative_error_map(image(value), image([](int, int) { return 1.0f; }), w, h, 0.0)});
  EXPECT_DOUBLE_EQ(summary.brighter, 20.0 / 240);
  EXPECT_DOUBLE_EQ(summary.darker, 10.0 / 240);
}

TEST(TrueError, FramesArePooled) {
  const auto one = image([](int, int) { return 1.0f; });
  const RelativeErrorMap exact = relative_error_map(one, one, w, h, 0.0);
  const RelativeErrorMap off = relative_error_map(image([](int, int) { return 1.5f; }), one, w, h, 0.0);
  const RelativeErrorSummary summary = summarise_relative_errors({exact, off});
  EXPECT_EQ(summary.pixels, 480u);
  EXPECT_NEAR(summary.p50, 0.0, 1e-12);  // the 240th of 480
  EXPECT_NEAR(summary.p99, 0.5, 1e-6);
  EXPECT_NEAR(summary.mean, 0.25, 1e-6);  // 600 / 480 - 1
}

TEST(TrueError, BlurOfAnImpulseAndItsVariance) {
  // 31x31, the impulse in the middle: every pixel it reaches has its whole kernel inside.
  constexpr int n = 31;
  const auto impulse = image([](int x, int y) { return x == 15 && y == 15 ? 1.0f : 0.0f; }, n, n);
  const std::vector<double> blurred = gaussian_blur(impulse, n, n, 1.5);
  double sum = 0;
  for (double v : blurred) sum += v;
  EXPECT_NEAR(sum, 1.0, 1e-9);  // nothing lost
  EXPECT_NEAR(blurred[15 * n + 15], 1 / (kernel_sum(1) * kernel_sum(1)), 1e-9);
  EXPECT_NEAR(blurred[15 * n + 16], std::exp(-0.5 / 2.25) / (kernel_sum(1) * kernel_sum(1)), 1e-9);
  EXPECT_EQ(blurred[15 * n + 21], 0.0);  // beyond the radius, ceil(3 sigma) = 5
  // The variance of the blur of independent pixels of variance 1: the squared weights' sum.
  const std::vector<double> variance = blur_variance(image([](int, int) { return 1.0f; }, n, n), n, n, 1.5);
  const double interior = std::pow(kernel_sum(2) / (kernel_sum(1) * kernel_sum(1)), 2);
  EXPECT_NEAR(variance[15 * n + 15], interior, 1e-9);
  EXPECT_NEAR(interior, 1 / (4 * M_PI * 2.25), 1e-4);  // the continuous Gaussian's 1 / (4 pi sigma^2)
  EXPECT_GT(variance[0], interior);  // a corner averages fewer pixels
}

TEST(TrueError, StatedNoiseMatchesTheNoiseOfABlurredNoisyImage) {
  // A reference of luminance 1 with independent noise of standard deviation 0.2 per pixel:
  // the noise relative_noise states for its blur, against the spread of blurred noisy images.
  constexpr int size = 64;
  std::mt19937 random(7);
  std::normal_distribution<float> noise(0.0f, 0.2f);
  const std::vector<float> flat(size * size, 1.0f), variance(size * size, 0.04f);
  double squares = 0;
  int count = 0;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<float> noisy(size * size);
    for (float& v : noisy) v = 1.0f + noise(random);
    const std::vector<double> blurred = gaussian_blur(noisy, size, size, 1.5);
    for (int y = 8; y < size - 8; ++y)
      for (int x = 8; x < size - 8; ++x, ++count) squares += (blurred[y * size + x] - 1) * (blurred[y * size + x] - 1);
  }
  const double measured = std::sqrt(squares / count);
  std::vector<double> stated = relative_noise(flat, variance, size, size);
  std::sort(stated.begin(), stated.end());
  EXPECT_NEAR(sorted_quantile(stated, 0.5), measured, 0.05 * measured);
  EXPECT_NEAR(measured, 0.2 / (2 * std::sqrt(M_PI) * 1.5), 0.05 * measured);
}

TEST(TrueError, QuantileIsTheCeilRank) {
  const std::vector<double> sorted = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(sorted_quantile(sorted, 0.5), 5);
  EXPECT_EQ(sorted_quantile(sorted, 0.99), 10);
  EXPECT_EQ(sorted_quantile(sorted, 0.0), 1);
  EXPECT_TRUE(std::isnan(sorted_quantile({}, 0.5)));
}

TEST(TrueError, SizesMustAgree) {
  EXPECT_THROW(relative_error_map(std::vector<float>(4, 1.0f), std::vector<float>(6, 1.0f), 2, 2), std::invalid_argument);
  EXPECT_THROW(gaussian_blur(std::vector<float>(5, 1.0f), 2, 2, 1.5), std::invalid_argument);
}

}  // namespace
}  // namespace r2m::app

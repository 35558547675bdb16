#include "nodes/image/tonemap.h"

#include <gtest/gtest.h>

#include "graph/harness.h"
#include "nodes/image/image_payloads.h"

namespace r2m::image {
namespace {

std::shared_ptr<const RadianceImage> flat(int w, int h, glm::vec3 value) {
  auto image = std::make_shared<RadianceImage>(w, h);
  std::fill(image->pixels.begin(), image->pixels.end(), value);
  return image;
}

TEST(Tonemap, GreyMapsToStudioRangeLumaAndNeutralChroma) {
  graph::NodeHarness harness(tonemap_descriptor(), {{"gamma", "2"}});
  harness.set_input<RadianceImage>("direct", flat(32, 16, glm::vec3(0.25f)));
  harness.run(0);
  auto frame = harness.output<DisplayFrame>("frame");
  ASSERT_TRUE(frame);
  // 0.25 ^ (1/2) = 0.5 -> 16 + 219 * 0.5 = 125.5 -> 126 (rounded half away from zero).
  EXPECT_EQ(frame->yuv.y[0], 126);
  EXPECT_EQ(frame->yuv.cb[0], 128);
  EXPECT_EQ(frame->yuv.cr[0], 128);
  EXPECT_FLOAT_EQ(frame->luminance[5], 0.25f);
  // The inverse tone mapping recovers the luminance from the code value within rounding.
  EXPECT_NEAR(frame->tone_curve.luma_code_to_linear(frame->yuv.y[0]), 0.25f, 0.003f);
}

TEST(Tonemap, SumsRadianceInputsAndClipsWhite) {
  graph::NodeHarness harness(tonemap_descriptor());
  harness.set_input<RadianceImage>("direct", flat(16, 16, glm::vec3(0.6f)));
  harness.set_input<RadianceImage>("indirect", flat(16, 16, glm::vec3(0.6f)));
  harness.run(0);
  auto frame = harness.output<DisplayFrame>("frame");
  EXPECT_EQ(frame->yuv.y[0], 235);
  EXPECT_FLOAT_EQ(frame->luminance[0], 1.2f);
}

TEST(Tonemap, PureRedGivesBt601Chroma) {
  graph::NodeHarness harness(tonemap_descriptor());
  harness.set_input<RadianceImage>("direct", flat(16, 16, glm::vec3(1.0f, 0.0f, 0.0f)));
  harness.run(0);
  auto frame = harness.output<DisplayFrame>("frame");
  EXPECT_EQ(frame->yuv.y[0], 81);   // 16 + 219 * 0.299
  EXPECT_EQ(frame->yuv.cr[0], 240);  // 128 + 224 * 0.5
  EXPECT_EQ(frame->yuv.cb[0], 90);   // 128 - 224 * 0.168736
}

}  // namespace
}  // namespace r2m::image

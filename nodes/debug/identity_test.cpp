#include "nodes/debug/identity.h"

#include <chrono>

#include <gtest/gtest.h>

#include "graph/harness.h"
#include "nodes/image/image_payloads.h"

namespace r2m::debug {
namespace {

std::shared_ptr<const image::DisplayFrame> frame_of(int index) {
  auto frame = std::make_shared<image::DisplayFrame>();
  frame->frame = index;
  frame->yuv = image::YuvFrame(16, 16);
  frame->luminance.assign(16 * 16, 0.25f * static_cast<float>(index));
  return frame;
}

TEST(Identity, PassesTheSameFrameOnAndKeepsEqualInputsEqual) {
  graph::NodeHarness harness(identity_descriptor());
  const auto input = frame_of(3);
  harness.set_input<image::DisplayFrame>("frame", input, 42);
  harness.run(0);
  EXPECT_EQ(harness.output<image::DisplayFrame>("frame").get(), input.get());
  const std::uint64_t first_version = harness.output_value("frame").version;
  harness.run(1);
  EXPECT_EQ(harness.output_value("frame").version, first_version) << "same input version, same output version";
  harness.set_input<image::DisplayFrame>("frame", frame_of(4), 43);
  harness.run(2);
  EXPECT_NE(harness.output_value("frame").version, first_version);
}

TEST(Identity, ThrowsExactlyAtTheConfiguredFrame) {
  graph::NodeHarness harness(identity_descriptor(), {{"error_at", "2"}});
  harness.set_input<image::DisplayFrame>("frame", frame_of(0));
  EXPECT_NO_THROW(harness.run(0));
  EXPECT_NO_THROW(harness.run(1));
  try {
    harness.run(2);
    ADD_FAILURE() << "frame 2 should have thrown";
  } catch (const graph::NodeError& error) {
    EXPECT_NE(std::string(error.what()).find("frame 2"), std::string::npos) << error.what();
  }
  // Past the planned frame it passes frames on again (a harness may keep driving it).
  EXPECT_NO_THROW(harness.run(3));
}

TEST(Identity, NeverThrowsByDefault) {
  graph::NodeHarness harness(identity_descriptor());
  harness.set_input<image::DisplayFrame>("frame", frame_of(0));
  for (int frame = 0; frame < 50; ++frame) ASSERT_NO_THROW(harness.run(frame));
}

TEST(Identity, DelaysEachFrameAtLeastAsLongAsAsked) {
  graph::NodeHarness harness(identity_descriptor(), {{"delay_ms", "25"}});
  harness.set_input<image::DisplayFrame>("frame", frame_of(0));
  const auto start = std::chrono::steady_clock::now();
  harness.run(0);
  harness.run(1);
  const double elapsed_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_GE(elapsed_ms, 50.0);
}

}  // namespace
}  // namespace r2m::debug

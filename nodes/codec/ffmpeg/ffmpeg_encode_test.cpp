#include "nodes/codec/ffmpeg/ffmpeg_encode.h"

#include <gtest/gtest.h>

#include "graph/harness.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/image/image_payloads.h"
#include "nodes/sink/test_pattern.h"

namespace r2m::codec {
namespace {

graph::PipelineInfo small_pipeline(int frames) {
  graph::PipelineInfo pipeline;
  pipeline.width = 128;
  pipeline.height = 128;
  pipeline.fps = 30.0;
  pipeline.first_frame = 0;
  pipeline.last_frame = frames - 1;
  return pipeline;
}

std::shared_ptr<const image::DisplayFrame> display_frame(int index) {
  auto frame = std::make_shared<image::DisplayFrame>();
  frame->frame = index;
  frame->yuv = sink::moving_test_frame(128, 128, index);
  return frame;
}

std::string first_problem(const std::map<std::string, std::string>& parameters, graph::PipelineInfo pipeline) {
  try {
    graph::NodeHarness harness(ffmpeg_encode_descriptor(), parameters, pipeline);
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

TEST(FfmpegEncodeNode, EmitsEveryFrameOnceAndFlushesOnTheLastFrame) {
  constexpr int kFrames = 14;
  graph::NodeHarness harness(ffmpeg_encode_descriptor(), {{"qscale", "10"}, {"gop", "{n: 12, m: 3}"}},
                             small_pipeline(kFrames));
  std::vector<int> displayed;
  std::vector<std::int64_t> decode_times;
  for (int frame = 0; frame < kFrames; ++frame) {
    harness.set_input<image::DisplayFrame>("frame", display_frame(frame));
    harness.run(frame);
    const auto stream = harness.output<CodedPictures>("stream");
    ASSERT_TRUE(stream);
    EXPECT_EQ(stream->info.width, 128);
    EXPECT_EQ(stream->info.max_b_frames, 2);
    EXPECT_EQ(harness.counter("pictures"), static_cast<double>(stream->pictures.size()));
    for (const CodedPicture& picture : stream->pictures) {
      displayed.push_back(picture.display_index);
      decode_times.push_back(picture.dts);
      EXPECT_EQ(picture.quantiser_scale, 10);
    }
    // Frame stats carry each picture's figures under its display frame.
    int qscale_stats = 0;
    for (const auto& stat : harness.frame_stats())
      if (stat.name == "qscale") {
        EXPECT_EQ(std::get<double>(stat.value), 10.0);
        ++qscale_stats;
      }
    EXPECT_EQ(qscale_stats, static_cast<int>(stream->pictures.size()));
  }
  ASSERT_EQ(displayed.size(), static_cast<std::size_t>(kFrames));
  for (std::size_t k = 1; k < decode_times.size(); ++k) EXPECT_GT(decode_times[k], decode_times[k - 1]);
  std::sort(displayed.begin(), displayed.end());
  for (int i = 0; i < kFrames; ++i) EXPECT_EQ(displayed[i], i);
}

TEST(FfmpegEncodeNode, RejectsBadSettingsAtValidation) {
  EXPECT_NE(first_problem({{"qscale", "7"}}, small_pipeline(10)).find("even number"), std::string::npos);
  EXPECT_NE(first_problem({{"gop", "{n: 2, m: 3}"}}, small_pipeline(10)).find("must not exceed gop n"), std::string::npos);
  EXPECT_NE(first_problem({{"bitrate", "3e7"}}, small_pipeline(10)).find("level limit"), std::string::npos);
  graph::PipelineInfo odd = small_pipeline(10);
  odd.width = 120;
  EXPECT_NE(first_problem({}, odd).find("multiples of 16"), std::string::npos);
  graph::PipelineInfo odd_rate = small_pipeline(10);
  odd_rate.fps = 29.0;
  EXPECT_NE(first_problem({}, odd_rate).find("frame rate"), std::string::npos);
  graph::PipelineInfo ntsc = small_pipeline(10);
  ntsc.fps = 29.97;
  EXPECT_EQ(first_problem({{"standard", "mpeg1"}, {"qscale", "31"}, {"gop", "{m: 1}"}}, ntsc), "");
}

}  // namespace
}  // namespace r2m::codec

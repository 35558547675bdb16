#include "nodes/codec/mpeg_encode.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "graph/harness.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/codec/synthetic_sequence.h"
#include "nodes/image/image_payloads.h"

namespace r2m::codec {
namespace {

graph::PipelineInfo small_pipeline(int first, int last) {
  graph::PipelineInfo pipeline;
  pipeline.width = 96;
  pipeline.height = 72;  // not whole macroblocks: padded internally
  pipeline.fps = 30.0;
  pipeline.first_frame = first;
  pipeline.last_frame = last;
  return pipeline;
}

std::string first_problem(const std::map<std::string, std::string>& parameters, graph::PipelineInfo pipeline) {
  try {
    graph::NodeHarness harness(mpeg_encode_descriptor(), parameters, pipeline);
  } catch (const std::exception& error) {
    return error.what();
  }
  return "";
}

TEST(MpegEncodeNode, CodesEveryFrameOncePublishesDctAtOnceAndFlushesOnTheLastFrame) {
  constexpr int kFirst = 5, kLast = 18;
  graph::NodeHarness harness(mpeg_encode_descriptor(), {{"qscale", "10"}, {"gop", "{n: 12, m: 3}"}},
                             small_pipeline(kFirst, kLast));
  testing::SyntheticSequence sequence;
  sequence.width = 96;
  sequence.height = 72;
  std::vector<int> displayed;
  std::vector<std::int64_t> decode_times;
  for (int frame = kFirst; frame <= kLast; ++frame) {
    auto display = std::make_shared<image::DisplayFrame>();
    display->frame = frame;
    display->yuv = *sequence.render(frame);
    harness.set_input<image::DisplayFrame>("frame", display);
    harness.set_input<camera::MotionSource>("motion", sequence.motion(frame));
    harness.run(frame);
    const auto dct = harness.output<masking::LumaDct>("luma_dct");
    ASSERT_TRUE(dct);
    EXPECT_EQ(dct->frame, frame);
    EXPECT_EQ(dct->quantiser_scale, 10);
    const auto stream = harness.output<CodedPictures>("stream");
    const auto reconstructions = harness.output<Reconstructions>("reconstruction");
    ASSERT_TRUE(stream && reconstructions);
    EXPECT_EQ(stream->info.max_b_frames, 2);
    ASSERT_EQ(reconstructions->frames.size(), stream->pictures.size());
    EXPECT_EQ(harness.counter("pictures"), static_cast<double>(stream->pictures.size()));
    for (std::size_t i = 0; i < stream->pictures.size(); ++i) {
      const CodedPicture& picture = stream->pictures[i];
      displayed.push_back(picture.display_index);
      decode_times.push_back(picture.dts);
      EXPECT_EQ(picture.quantiser_scale, 10);
      EXPECT_EQ(reconstructions->display_indices[i], picture.display_index);
      EXPECT_EQ(reconstructions->frames[i]->height, 72);
      if (picture.display_index == kFirst) {
        EXPECT_EQ(picture.picture_type, 'I');
      }
    }
  }
  ASSERT_EQ(displayed.size(), static_cast<std::size_t>(kLast - kFirst + 1));
  for (std::size_t k = 1; k < decode_times.size(); ++k) EXPECT_GT(decode_times[k], decode_times[k - 1]);
  std::sort(displayed.begin(), displayed.end());
  for (int i = 0; i <= kLast - kFirst; ++i) EXPECT_EQ(displayed[i], kFirst + i);
}

TEST(MpegEncodeNode, TransformsTheLumaOnlyWhenItsDctIsConsumed) {
  const graph::PipelineInfo pipeline = small_pipeline(0, 7);
  const std::map<std::string, std::string> parameters = {{"qscale", "10"}, {"gop", "{n: 6, m: 3}"}};
  const std::vector<std::string> neither = {"luma_dct", "luma_dct_quantised"};
  graph::NodeHarness consumed(mpeg_encode_descriptor(), parameters, pipeline);
  graph::NodeHarness original_only(mpeg_encode_descriptor(), parameters, pipeline, nullptr, {"luma_dct_quantised"});
  graph::NodeHarness quantised_only(mpeg_encode_descriptor(), parameters, pipeline, nullptr, {"luma_dct"});
  graph::NodeHarness unconsumed(mpeg_encode_descriptor(), parameters, pipeline, nullptr, neither);
  graph::NodeHarness adaptive(mpeg_encode_descriptor(), {{"qscale", "10"}, {"adaptive_quantisation", "true"}}, pipeline,
                              nullptr, neither);
  testing::SyntheticSequence sequence;
  sequence.width = 96;
  sequence.height = 72;
  for (int frame = 0; frame <= 7; ++frame) {
    auto display = std::make_shared<image::DisplayFrame>();
    display->frame = frame;
    display->yuv = *sequence.render(frame);
    for (graph::NodeHarness* harness : {&consumed, &original_only, &quantised_only, &unconsumed, &adaptive}) {
      harness->set_input<image::DisplayFrame>("frame", display);
      harness->set_input<camera::MotionSource>("motion", sequence.motion(frame));
      harness->run(frame);
    }
    const auto both = consumed.output<masking::LumaDct>("luma_dct");
    ASSERT_TRUE(both);
    EXPECT_EQ(consumed.output<masking::LumaDct>("luma_dct_quantised"), both);  // one payload on both ports
    EXPECT_EQ(both->dequantized.size(), both->original.size());
    // c~ only for a consumer of luma_dct_quantised; c is the same either way.
    const auto original = original_only.output<masking::LumaDct>("luma_dct");
    ASSERT_TRUE(original);
    EXPECT_TRUE(original->dequantized.empty());
    EXPECT_EQ(original->original, both->original);
    const auto quantised = quantised_only.output<masking::LumaDct>("luma_dct_quantised");
    ASSERT_TRUE(quantised);
    EXPECT_EQ(quantised->original, both->original);
    EXPECT_EQ(quantised->dequantized, both->dequantized);
    EXPECT_FALSE(unconsumed.output<masking::LumaDct>("luma_dct"));
    EXPECT_FALSE(unconsumed.output<masking::LumaDct>("luma_dct_quantised"));
    const auto adapted = adaptive.output<masking::LumaDct>("luma_dct");  // its quantiser reads c, not c~
    ASSERT_TRUE(adapted);
    EXPECT_TRUE(adapted->dequantized.empty());
    const auto with = consumed.output<CodedPictures>("stream");
    for (const graph::NodeHarness* harness : {&original_only, &quantised_only, &unconsumed}) {
      const auto other = harness->output<CodedPictures>("stream");
      ASSERT_EQ(with->pictures.size(), other->pictures.size());
      for (std::size_t i = 0; i < with->pictures.size(); ++i) EXPECT_EQ(with->pictures[i].bytes, other->pictures[i].bytes);
    }
  }
}

TEST(MpegEncodeNode, RejectsBadSettingsAtValidation) {
  EXPECT_NE(first_problem({{"qscale", "7"}}, small_pipeline(0, 9)).find("linear quantiser_scale"), std::string::npos);
  EXPECT_NE(first_problem({{"gop", "{n: 2, m: 3}"}}, small_pipeline(0, 9)).find("exceeds the GOP size"), std::string::npos);
  EXPECT_NE(first_problem({{"standard", "mpeg1"}}, small_pipeline(0, 9)).find("MPEG-1"), std::string::npos);
  EXPECT_NE(first_problem({{"bitrate", "9e7"}}, small_pipeline(0, 9)), "");  // beyond High level's 80 Mbit/s
  graph::PipelineInfo large = small_pipeline(0, 9);
  large.width = 1920;
  large.height = 1080;
  EXPECT_EQ(first_problem({}, large), "");
  large.fps = 60;  // 1920x1080 at 60 fps exceeds High level's sample rate
  EXPECT_NE(first_problem({}, large).find("level"), std::string::npos);
  graph::PipelineInfo odd = small_pipeline(0, 9);
  odd.width = 95;
  EXPECT_NE(first_problem({}, odd).find("even"), std::string::npos);
  graph::PipelineInfo odd_rate = small_pipeline(0, 9);
  odd_rate.fps = 29.0;
  EXPECT_NE(first_problem({}, odd_rate).find("frame rate"), std::string::npos);
  EXPECT_EQ(first_problem({{"q_scale_type", "nonlinear"}, {"qscale", "9"}}, small_pipeline(0, 9)).find("non-linear") ==
                std::string::npos,
            false);
  graph::PipelineInfo ntsc = small_pipeline(0, 9);
  ntsc.fps = 29.97;
  EXPECT_EQ(first_problem({{"standard", "mpeg1"}, {"qscale", "30"}, {"gop", "{m: 1}"}}, ntsc), "");
  EXPECT_EQ(first_problem({{"bitrate", "{schedule: {0: 4e6, 5: 1e6}}"}}, small_pipeline(0, 9)), "");
}

}  // namespace
}  // namespace r2m::codec

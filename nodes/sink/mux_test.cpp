#include "nodes/sink/mux.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "graph/harness.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/codec/ffmpeg/ffmpeg_encode.h"
#include "nodes/image/image_payloads.h"
#include "nodes/sink/muxer.h"
#include "nodes/sink/test_pattern.h"
#include "nodes/sink/video_decoder.h"

namespace r2m::sink {
namespace {

constexpr int kFrames = 20;

graph::PipelineInfo small_pipeline() {
  graph::PipelineInfo pipeline;
  pipeline.width = 128;
  pipeline.height = 128;
  pipeline.last_frame = kFrames - 1;
  return pipeline;
}

// ffmpeg_encode feeding mux frame by frame, as a pipeline would.
void run_encode_and_mux(graph::NodeHarness& mux, const graph::PipelineInfo& pipeline) {
  graph::NodeHarness encode(codec::ffmpeg_encode_descriptor(), {{"qscale", "6"}}, pipeline);
  for (int frame = 0; frame < kFrames; ++frame) {
    auto display = std::make_shared<image::DisplayFrame>();
    display->yuv = moving_test_frame(128, 128, frame);
    encode.set_input<image::DisplayFrame>("frame", display);
    encode.run(frame);
    mux.set_input<codec::CodedPictures>("stream", encode.output<codec::CodedPictures>("stream"));
    mux.run(frame);
  }
  mux.close();
}

TEST(MuxNode, WritesADecodableFileIntoTheOutputDirectory) {
  const std::filesystem::path directory =
      std::filesystem::temp_directory_path() / ("r2m_mux_node_" + std::to_string(getpid()));
  graph::OutputFiles files(directory, {});
  const graph::PipelineInfo pipeline = small_pipeline();
  graph::NodeHarness mux(mux_descriptor(), {{"path", "video.ts"}}, pipeline, &files);
  run_encode_and_mux(mux, pipeline);
  const std::vector<image::YuvFrame> frames = decode_video_file((directory / "video.ts").string());
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) EXPECT_EQ(read_test_frame_number(frames[i]), i);
  std::filesystem::remove_all(directory);
}

TEST(MuxNode, RejectsAnUnknownContainerAtValidation) {
  try {
    graph::NodeHarness mux(mux_descriptor(), {{"path", "video.avi"}}, small_pipeline());
    FAIL() << "an .avi path must be refused";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("video.avi"), std::string::npos) << error.what();
  }
  EXPECT_THROW(graph::NodeHarness(mux_descriptor(), {{"path", "v.ts"}, {"format", "no_such_muxer"}}, small_pipeline()),
               std::invalid_argument);
}

TEST(MuxNode, AnUnwritablePathFailsAtTheFirstFrameNamingThePath) {
  const graph::PipelineInfo pipeline = small_pipeline();
  graph::NodeHarness mux(mux_descriptor(), {{"path", "/nonexistent-r2m-dir/video.mpg"}}, pipeline);
  try {
    run_encode_and_mux(mux, pipeline);
    FAIL() << "the file cannot be created";
  } catch (const MuxError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent-r2m-dir/video.mpg"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace r2m::sink

// Failure injection (robustness): a node that throws at frame k, an output folder
// that cannot be created, a video path into a missing folder, and a full disk. Each run must
// stop with a clear message and exit code 1, and what was written before the failure must
// stay a valid video.
#include <gtest/gtest.h>

#include "nodes/sink/video_decoder.h"
#include "tests/test_support.h"

namespace r2m {
namespace {

using testing::run_r2m;
using testing::TemporaryFolder;

const char* const fault_pipeline = "tests/robustness/pipelines/cornell-box-fault.yaml";

std::string quoted(const std::filesystem::path& path) { return "'" + path.string() + "'"; }

testing::CommandResult run_fault_pipeline(const std::filesystem::path& out, const std::string& extra) {
  return run_r2m(std::string("run ") + fault_pipeline + " --quiet --out " + quoted(out) + " " + extra);
}

TEST(FailureInjection, NodeThrowingAtFrameKStopsTheRunNamingNodeAndFrame) {
  TemporaryFolder folder;
  const int fault_frame = 6;
  const auto result = run_fault_pipeline(folder.path(), "--set fault.error_at=" + std::to_string(fault_frame));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("node 'fault' (identity) failed at frame 6"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("injected failure"), std::string::npos) << result.output;

  // The video holds exactly the frames before the fault: the executor lets the frames in
  // flight ahead of the failed one finish, and the GOP is I/P only, so no picture waits for
  // a later anchor.
  const std::filesystem::path video = folder.path() / "video.m2v";
  ASSERT_TRUE(std::filesystem::exists(video)) << result.output;
  std::vector<image::YuvFrame> frames;
  ASSERT_NO_THROW(frames = sink::decode_video_file(video.string())) << "the partial video must decode cleanly";
  EXPECT_EQ(static_cast<int>(frames.size()), fault_frame);

  // The run's reports are written even for a failed run.
  EXPECT_NO_THROW(testing::read_json(folder.path() / "stats.json"));
  EXPECT_NO_THROW(testing::read_json(folder.path() / "trace.json"));
}

TEST(FailureInjection, FramesBeforeTheFaultAreThoseOfAFullRun) {
  TemporaryFolder failed, complete;
  const auto failed_run = run_fault_pipeline(failed.path(), "--set fault.error_at=5");
  ASSERT_EQ(failed_run.exit_code, 1) << failed_run.output;
  const auto complete_run = run_fault_pipeline(complete.path(), "--set fault.error_at=-1 --frames 5");
  ASSERT_EQ(complete_run.exit_code, 0) << complete_run.output;

  const auto partial = sink::decode_video_file((failed.path() / "video.m2v").string());
  const auto reference = sink::decode_video_file((complete.path() / "video.m2v").string());
  ASSERT_EQ(reference.size(), 5u);
  ASSERT_EQ(partial.size(), 5u);
  for (std::size_t i = 0; i < partial.size(); ++i)
    EXPECT_EQ(sink::luma_psnr(reference[i], partial[i]), 100.0) << "frame " << i << " differs from the full run";
}

TEST(FailureInjection, FaultAtTheFirstFrameFailsCleanly) {
  TemporaryFolder folder;
  const auto result = run_fault_pipeline(folder.path(), "--set fault.error_at=0");
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("node 'fault' (identity) failed at frame 0"), std::string::npos) << result.output;
  EXPECT_EQ(result.output.find("Segmentation"), std::string::npos) << result.output;
}

TEST(FailureInjection, FaultInAStaticSceneFiresAlthoughItsInputsAreCached) {
  // In a static scene every node upstream of the fault is skipped after frame 0; the fault
  // must still see frame k.
  TemporaryFolder folder;
  std::string pipeline = testing::read_bytes(testing::source_dir() / fault_pipeline);
  const std::string dynamic_scene = "../../../scenes/cornell-box.yaml";
  pipeline.replace(pipeline.find(dynamic_scene), dynamic_scene.size(),
                   (testing::source_dir() / "scenes/cornell-box-static.yaml").string());
  const std::filesystem::path file = folder.path() / "static-fault.yaml";
  std::ofstream(file) << pipeline;
  const auto result = run_r2m("run " + quoted(file) + " --quiet --out " + quoted(folder.path() / "out") +
                              " --set fault.error_at=4");
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("node 'fault' (identity) failed at frame 4"), std::string::npos) << result.output;
  EXPECT_NO_THROW(sink::decode_video_file((folder.path() / "out" / "video.m2v").string()));
}

TEST(FailureInjection, SlowStageChangesNothingButTime) {
  // A delay in one stage reorders when work happens, never what is computed.
  TemporaryFolder slow, fast;
  ASSERT_EQ(run_fault_pipeline(slow.path(), "--frames 4 --set fault.error_at=-1 --set fault.delay_ms=40").exit_code, 0);
  ASSERT_EQ(run_fault_pipeline(fast.path(), "--frames 4 --set fault.error_at=-1").exit_code, 0);
  EXPECT_EQ(testing::read_bytes(slow.path() / "video.m2v"), testing::read_bytes(fast.path() / "video.m2v"));
}

TEST(FailureInjection, OutputFolderUnderARegularFileIsAClearError) {
  TemporaryFolder folder;
  const std::filesystem::path regular_file = folder.path() / "not-a-folder";
  std::ofstream(regular_file) << "x";
  const auto result = run_fault_pipeline(regular_file / "out", "--set fault.error_at=-1 --frames 2");
  EXPECT_NE(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("error"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("not-a-folder"), std::string::npos) << "the message must name the path: " << result.output;
}

TEST(FailureInjection, VideoPathIntoAMissingFolderIsAClearError) {
  TemporaryFolder folder;
  const std::filesystem::path video = folder.path() / "missing" / "folder" / "video.m2v";
  const auto result = run_fault_pipeline(folder.path(), "--set fault.error_at=-1 --frames 2 --set out.path=" + quoted(video));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("node 'out' (mux)"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find(video.string()), std::string::npos) << result.output;
}

TEST(FailureInjection, FullDiskIsAClearError) {
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full on this system";
  TemporaryFolder folder;
  const auto result = run_fault_pipeline(folder.path(),
                                         "--set fault.error_at=-1 --frames 3 --set out.path=/dev/full --set out.format=mpegts");
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("node 'out' (mux)"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("/dev/full"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("No space left on device"), std::string::npos) << result.output;
}

}  // namespace
}  // namespace r2m

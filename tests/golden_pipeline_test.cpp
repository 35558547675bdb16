// Golden pipelines (DESIGN.md "Tests", tier 3): real pipelines run through the real program
// and judged by metrics — decodable video with the right frame count, coded frames close
// to the rendered ones, stats and trace that name every node — not by hashes that any
// optimisation would break. Bit-exactness is asserted only between runs of one build
// (rerun, thread count), which is the determinism the product promises.
#include <fstream>
#include <iterator>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "app/compare/image_files.h"
#include "nodes/sink/video_decoder.h"
#include "tests/test_support.h"

namespace r2m {
namespace {

using testing::read_json;
using testing::run_r2m;
using testing::TemporaryFolder;

constexpr int kFrames = 10;
const char* kSmall = "--frames 10 --resolution 128x128 --quiet";

// Luma of an RGB PNG as the tonemap node computes it (BT.601, studio range), rounded.
image::YuvFrame luma_of_png(const std::filesystem::path& path) {
  const std::optional<app::RgbImage> rgb = app::read_png(path);
  if (!rgb) throw std::runtime_error("cannot read " + path.string());
  image::YuvFrame frame(rgb->width, rgb->height);
  const std::vector<float> luma = app::studio_luma(*rgb);
  for (std::size_t i = 0; i < luma.size(); ++i) frame.y[i] = static_cast<std::uint8_t>(std::lround(luma[i]));
  return frame;
}

class CornellBox : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = new TemporaryFolder();
    result_ = run_r2m(std::string("run pipelines/cornell-box.yaml ") + kSmall + " --save-frames --out '" +
                      (folder_->path() / "a").string() + "'");
  }
  static void TearDownTestSuite() {
    delete folder_;
    folder_ = nullptr;
  }
  static std::filesystem::path out() { return folder_->path() / "a"; }
  static std::filesystem::path video() {
    for (const auto& entry : std::filesystem::directory_iterator(out()))
      if (entry.path().extension() == ".mpg" || entry.path().extension() == ".m2v") return entry.path();
    return out() / "video.mpg";
  }
  static TemporaryFolder* folder_;
  static testing::CommandResult result_;
};
TemporaryFolder* CornellBox::folder_ = nullptr;
testing::CommandResult CornellBox::result_;

TEST_F(CornellBox, RunSucceedsAndWritesVideoStatsTrace) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  EXPECT_TRUE(std::filesystem::exists(video()));
  EXPECT_TRUE(std::filesystem::exists(out() / "stats.json"));
  EXPECT_TRUE(std::filesystem::exists(out() / "trace.json"));
}

TEST_F(CornellBox, VideoDecodesCleanlyWithEveryFrame) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  const auto frames = sink::decode_video_file(video().string());
  EXPECT_EQ(static_cast<int>(frames.size()), kFrames);
  // The ffmpeg command line, as a user would check it, prints nothing for a clean stream.
  const std::string command = "ffmpeg -v error -i '" + video().string() + "' -f null - 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  char buffer[256];
  std::string printed;
  while (fgets(buffer, sizeof buffer, pipe)) printed += buffer;
  EXPECT_EQ(pclose(pipe), 0);
  EXPECT_EQ(printed, "");
}

TEST_F(CornellBox, CodedFramesStayCloseToRenderedFrames) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  const auto decoded = sink::decode_video_file(video().string());
  ASSERT_EQ(static_cast<int>(decoded.size()), kFrames);
  for (int f = 0; f < kFrames; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "%04d.png", f);
    const image::YuvFrame rendered = luma_of_png(out() / "frames" / name);
    // The bound: the default pipeline codes at a fine quantiser; 30 dB on luma is well below
    // what it reaches and far above what a broken or misaligned stream gives.
    EXPECT_GT(sink::luma_psnr(rendered, decoded[f]), 30.0) << "frame " << f;
  }
}

TEST_F(CornellBox, StatsAndTraceNameEveryNode) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  const auto stats = read_json(out() / "stats.json");
  EXPECT_EQ(stats["frame_count"], kFrames);
  EXPECT_EQ(stats["resolution"], nlohmann::json::array({128, 128}));
  EXPECT_EQ(stats["fps"], 30.0);
  ASSERT_EQ(stats["frames"].size(), static_cast<std::size_t>(kFrames));
  std::set<std::string> nodes;
  for (const auto& [name, node] : stats["nodes"].items()) nodes.insert(name);
  EXPECT_GE(nodes.size(), 5u);
  for (const auto& frame : stats["frames"]) {
    for (const std::string& node : nodes) EXPECT_TRUE(frame["nodes"].contains(node)) << node;
    EXPECT_TRUE(frame.contains("picture_type"));
    EXPECT_TRUE(frame.contains("bits"));
    EXPECT_TRUE(frame.contains("qscale"));
  }
  const auto trace = read_json(out() / "trace.json");
  std::set<std::string> traced;
  for (const auto& event : trace["traceEvents"])
    if (event["ph"] == "X") traced.insert(event["name"].get<std::string>());
  EXPECT_EQ(traced, nodes);
}

TEST_F(CornellBox, RerunAndSingleThreadGiveBitIdenticalVideo) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  const auto again = run_r2m(std::string("run pipelines/cornell-box.yaml ") + kSmall + " --out '" +
                             (folder_->path() / "b").string() + "'");
  ASSERT_EQ(again.exit_code, 0) << again.output;
  const auto single = run_r2m(std::string("run pipelines/cornell-box.yaml ") + kSmall + " --threads 1 --out '" +
                              (folder_->path() / "c").string() + "'");
  ASSERT_EQ(single.exit_code, 0) << single.output;
  const std::string name = video().filename().string();
  const std::string first = testing::read_bytes(video());
  EXPECT_FALSE(first.empty());
  EXPECT_EQ(first, testing::read_bytes(folder_->path() / "b" / name));
  EXPECT_EQ(first, testing::read_bytes(folder_->path() / "c" / name));
}

// Nothing moves: after frame 0 the geometry, photons, tree, eye rays and direct light are cached
// by version, and the indirect light keeps every cut, those of frame 0's relative rule included,
// whose error the encoder's map allows: from frame 2 on not one shadow ray is traced and every
// displayed frame has the same bits (frame 1 may re-cut the few pixels whose map is tighter than
// the relative rule's cut).
TEST(StaticCornellBox, FramesAfterTheFirstAreCachedOrKeptAndIdentical) {
  TemporaryFolder folder;
  const auto result = run_r2m(std::string("run pipelines/cornell-box-static.yaml ") + kSmall + " --save-frames --out '" +
                              folder.path().string() + "'");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto stats = read_json(folder.path() / "stats.json");
  int checked = 0, shaders = 0;
  for (const auto& frame : stats["frames"]) {
    const int index = frame["index"].get<int>();
    for (const auto& [name, node] : frame["nodes"].items()) {
      if (node["type"] == "accel_update") {
        EXPECT_EQ(node["cached"].get<bool>(), index != 0) << "frame " << index;
        ++checked;
      }
      if (node["type"] == "cached_indirect" && index >= 2) {
        EXPECT_EQ(node["counters"]["shadow_rays"].get<double>(), 0.0) << "frame " << index;
        EXPECT_GT(node["counters"]["pixels_reused"].get<double>(), 0.0) << "frame " << index;
        ++shaders;
      }
    }
  }
  EXPECT_EQ(checked, kFrames);
  EXPECT_EQ(shaders, kFrames - 2);
  const auto bytes_of = [&](int index) {
    std::ifstream in(folder.path() / "frames" / fmt::format("{:04d}.png", index), std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string second = bytes_of(1);
  ASSERT_FALSE(second.empty());
  for (int index = 2; index < kFrames; ++index) EXPECT_EQ(bytes_of(index), second) << "frame " << index;
}

}  // namespace
}  // namespace r2m

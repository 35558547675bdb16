#include "nodes/sink/muxer.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "nodes/codec/ffmpeg/ffmpeg_encoder.h"
#include "nodes/sink/test_pattern.h"
#include "nodes/sink/video_decoder.h"

namespace r2m::sink {
namespace {

constexpr int kSize = 128;
constexpr int kFrames = 30;
constexpr int kQscale = 6;
// Measured 44.4-49.4 dB per picture at qscale 6 on this pattern (I-only, IPPP, IBBP); the
// bound leaves room for encoder changes while still catching a wrong frame or a broken
// reference.
constexpr double kMinimumPsnr = 34.0;

struct Gop {
  const char* name;
  int n;
  int m;
};
void PrintTo(const Gop& gop, std::ostream* out) { *out << gop.name << " (N=" << gop.n << ", M=" << gop.m << ")"; }
constexpr Gop kGops[] = {{"I-only", 1, 1}, {"IPPP", 12, 1}, {"IBBP", 12, 3}};
const char* const kExtensions[] = {"m2v", "mpg", "ts", "mp4", "mkv"};

std::filesystem::path temporary_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("r2m_muxer_" + std::to_string(getpid()) + "_" + name);
}

std::vector<codec::CodedPicture> encode(const Gop& gop, codec::VideoStandard standard = codec::VideoStandard::mpeg2,
                                        codec::StreamInfo* info = nullptr) {
  codec::FfmpegEncoderSettings settings;
  settings.standard = standard;
  settings.width = kSize;
  settings.height = kSize;
  settings.gop_n = gop.n;
  settings.gop_m = gop.m;
  settings.qscale = kQscale;
  codec::FfmpegEncoder encoder(settings);
  if (info != nullptr) *info = encoder.stream_info();
  std::vector<codec::CodedPicture> pictures;
  for (int i = 0; i < kFrames; ++i)
    for (auto& picture : encoder.push(i, moving_test_frame(kSize, kSize, i)).pictures) pictures.push_back(std::move(picture));
  for (auto& picture : encoder.flush().pictures) pictures.push_back(std::move(picture));
  return pictures;
}

void mux(const std::vector<codec::CodedPicture>& pictures, const codec::StreamInfo& info, const MuxerSettings& settings) {
  Muxer muxer(settings, info);
  for (const auto& picture : pictures) muxer.write(picture);
  muxer.close();
}

std::vector<char> file_bytes(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

void expect_frames_in_display_order(const DecodedVideo& video, int count) {
  EXPECT_TRUE(video.error_messages.empty()) << video.error_messages.front();
  ASSERT_EQ(static_cast<int>(video.frames.size()), count);
  for (int i = 0; i < count; ++i) {
    EXPECT_EQ(read_test_frame_number(video.frames[i]), i) << "decoded frame " << i;
    EXPECT_GT(luma_psnr(moving_test_frame(kSize, kSize, i), video.frames[i]), kMinimumPsnr) << "decoded frame " << i;
  }
}

class MuxerMatrix : public testing::TestWithParam<std::tuple<Gop, const char*>> {};

TEST_P(MuxerMatrix, DecodesEveryFrameInOrderWithSteadyTimestampsAndRerunsBitIdentically) {
  const auto& [gop, extension] = GetParam();
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode(gop, codec::VideoStandard::mpeg2, &info);
  const std::filesystem::path first = temporary_path(std::string(gop.name) + "_a." + extension);
  const std::filesystem::path second = temporary_path(std::string(gop.name) + "_b." + extension);
  mux(pictures, info, {.path = first.string()});
  mux(pictures, info, {.path = second.string()});

  const DecodedVideo video = decode_video(first.string());
  expect_frames_in_display_order(video, kFrames);
  // PTS through B-picture reordering: frame i shows i frame periods after frame 0. A program
  // stream carries one PTS per PES packet, so pictures that start inside a packet have none,
  // and the last of them cannot be recovered; every timestamp present must still fit.
  ASSERT_EQ(video.timestamps_seconds.size(), video.frames.size());
  if (std::string(extension) != "m2v") {  // a raw elementary stream has no timestamps to check
    ASSERT_FALSE(std::isnan(video.timestamps_seconds.front()));
    int timed_frames = 0;
    for (std::size_t i = 0; i < video.timestamps_seconds.size(); ++i) {
      if (std::isnan(video.timestamps_seconds[i])) continue;
      ++timed_frames;
      EXPECT_NEAR(video.timestamps_seconds[i] - video.timestamps_seconds.front(), static_cast<double>(i) / 30.0, 1e-3)
          << "frame " << i;
    }
    EXPECT_GE(timed_frames, std::string(extension) == "mpg" ? kFrames / 2 : kFrames);
  }
  EXPECT_EQ(file_bytes(first), file_bytes(second));
  std::filesystem::remove(first);
  std::filesystem::remove(second);
}

INSTANTIATE_TEST_SUITE_P(GopsAndContainers, MuxerMatrix, testing::Combine(testing::ValuesIn(kGops), testing::ValuesIn(kExtensions)),
                         [](const auto& info) {
                           std::string name = std::string(std::get<0>(info.param).name) + "_" + std::get<1>(info.param);
                           name.erase(std::remove(name.begin(), name.end(), '-'), name.end());
                           return name;
                         });

TEST(Muxer, ChoosesTheContainerFromTheExtensionAndStandard) {
  using codec::VideoStandard;
  EXPECT_EQ(muxer_format_for({.path = "a/b.M2V"}, VideoStandard::mpeg2), "mpeg2video");
  EXPECT_EQ(muxer_format_for({.path = "b.m1v"}, VideoStandard::mpeg1), "mpeg1video");
  EXPECT_EQ(muxer_format_for({.path = "b.mpg"}, VideoStandard::mpeg2), "vob");
  EXPECT_EQ(muxer_format_for({.path = "b.mpg"}, VideoStandard::mpeg1), "mpeg");
  EXPECT_EQ(muxer_format_for({.path = "b.ts"}, VideoStandard::mpeg2), "mpegts");
  EXPECT_EQ(muxer_format_for({.path = "b.mp4"}, VideoStandard::mpeg2), "mp4");
  EXPECT_EQ(muxer_format_for({.path = "b.mkv"}, VideoStandard::mpeg2), "matroska");
  EXPECT_EQ(muxer_format_for({.path = "b.bin", .format = "mpegts"}, VideoStandard::mpeg2), "mpegts");
  EXPECT_THROW(muxer_format_for({.path = "b.ts", .format = "no_such_muxer"}, VideoStandard::mpeg2), MuxError);
  try {
    muxer_format_for({.path = "dir.v2/video"}, VideoStandard::mpeg2);
    FAIL() << "no extension must be refused";
  } catch (const MuxError& error) {
    EXPECT_NE(std::string(error.what()).find("dir.v2/video"), std::string::npos) << error.what();
  }
}

TEST(Muxer, Mpeg1GoesIntoSystemAndTransportStreams) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IPPP", 12, 1}, codec::VideoStandard::mpeg1, &info);
  for (const char* extension : {"mpg", "ts", "m1v"}) {
    SCOPED_TRACE(extension);
    const std::filesystem::path path = temporary_path(std::string("mpeg1.") + extension);
    mux(pictures, info, {.path = path.string()});
    const DecodedVideo video = decode_video(path.string());
    EXPECT_EQ(video.codec, "mpeg1video");
    expect_frames_in_display_order(video, kFrames);
    std::filesystem::remove(path);
  }
}

TEST(Muxer, AnExplicitFormatOverridesTheExtension) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IBBP", 12, 3}, codec::VideoStandard::mpeg2, &info);
  const std::filesystem::path path = temporary_path("explicit.bin");
  mux(pictures, info, {.path = path.string(), .format = "mpegts"});
  const DecodedVideo video = decode_video(path.string());
  EXPECT_EQ(video.container, "mpegts");
  expect_frames_in_display_order(video, kFrames);
  std::filesystem::remove(path);
}

TEST(Muxer, LowLatencyTransportStreamPresentsEarlier) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IPPP", 12, 1}, codec::VideoStandard::mpeg2, &info);
  const std::filesystem::path buffered = temporary_path("buffered.ts");
  const std::filesystem::path live = temporary_path("live.ts");
  mux(pictures, info, {.path = buffered.string()});
  mux(pictures, info, {.path = live.string(), .low_latency = true});
  const DecodedVideo buffered_video = decode_video(buffered.string());
  const DecodedVideo live_video = decode_video(live.string());
  expect_frames_in_display_order(live_video, kFrames);
  ASSERT_FALSE(buffered_video.timestamps_seconds.empty());
  // libavformat's default mux delay pushes the first presentation 0.7 s late.
  EXPECT_LT(live_video.timestamps_seconds.front() + 0.5, buffered_video.timestamps_seconds.front());
  std::filesystem::remove(buffered);
  std::filesystem::remove(live);
}

// The in-memory output gets what the file gets, each picture's bytes as soon as it is written
// (for the TS and the elementary stream; the program stream muxer fills whole packs first).
TEST(Muxer, AnOutputFunctionReceivesTheFileBytesPictureByPicture) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IPPP", 12, 1}, codec::VideoStandard::mpeg2, &info);
  for (const char* format : {"mpegts", "mpeg2video"}) {
    SCOPED_TRACE(format);
    const std::filesystem::path path = temporary_path(std::string("memory.") + format);
    mux(pictures, info, {.path = path.string(), .format = format});
    std::vector<char> received;
    std::size_t received_before = 0;
    MuxerSettings settings{.path = "memory", .format = format};
    settings.output = [&](const std::uint8_t* data, std::size_t size) { received.insert(received.end(), data, data + size); };
    Muxer muxer(settings, info);
    for (const auto& picture : pictures) {
      muxer.write(picture);
      EXPECT_GE(received.size(), received_before + picture.bytes.size()) << "display " << picture.display_index;
      received_before = received.size();
    }
    muxer.close();
    EXPECT_TRUE(received == file_bytes(path));
    std::filesystem::remove(path);
  }
}

TEST(Muxer, AnOptionTheFormatDoesNotKnowIsAnError) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"I-only", 1, 1}, codec::VideoStandard::mpeg2, &info);
  MuxerSettings settings{.path = "memory", .format = "mpegts"};
  settings.output = [](const std::uint8_t*, std::size_t) {};
  settings.format_options = {{"pat_period", "1"}, {"no_such_option", "1"}};
  Muxer muxer(settings, info);
  try {
    muxer.write(pictures[0]);
    FAIL() << "an unknown option must fail";
  } catch (const MuxError& error) {
    EXPECT_NE(std::string(error.what()).find("no option 'no_such_option'"), std::string::npos) << error.what();
  }
}

TEST(Muxer, UnwritablePathNamesThePathAndTheReason) {
  codec::StreamInfo info{.width = kSize, .height = kSize};
  try {
    Muxer muxer({.path = "/nonexistent-r2m-dir/video.ts"}, info);
    FAIL() << "opening a file in a missing directory must fail";
  } catch (const MuxError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("/nonexistent-r2m-dir/video.ts"), std::string::npos) << message;
    EXPECT_NE(message.find("No such file or directory"), std::string::npos) << message;
  }
}

TEST(Muxer, AFullDeviceFailsAtTheFirstWrite) {
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full on this system";
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IPPP", 12, 1}, codec::VideoStandard::mpeg2, &info);
  Muxer muxer({.path = "/dev/full", .format = "mpegts"}, info);
  try {
    for (const auto& picture : pictures) muxer.write(picture);
    muxer.close();
    FAIL() << "writing to /dev/full must fail";
  } catch (const MuxError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("/dev/full"), std::string::npos) << message;
    EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  }
}

// A run stopped early (here: a process that exits without closing the muxer) leaves a file
// that decodes up to the last picture it was given.
TEST(Muxer, AFileCutShortDecodesUpToItsLastPicture) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"IBBP", 12, 3}, codec::VideoStandard::mpeg2, &info);
  constexpr int kWritten = 20;
  std::vector<int> expected_frames;
  for (int k = 0; k < kWritten; ++k) expected_frames.push_back(pictures[k].display_index);
  std::sort(expected_frames.begin(), expected_frames.end());

  for (const char* extension : {"ts", "m2v"}) {
    SCOPED_TRACE(extension);
    const std::filesystem::path path = temporary_path(std::string("cut.") + extension);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      auto* muxer = new Muxer({.path = path.string()}, info);  // never closed: the process just stops
      for (int k = 0; k < kWritten; ++k) muxer->write(pictures[k]);
      _exit(0);
    }
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);

    const DecodedVideo video = decode_video(path.string());
    EXPECT_TRUE(video.error_messages.empty()) << video.error_messages.front();
    ASSERT_EQ(video.frames.size(), expected_frames.size());
    for (std::size_t i = 0; i < expected_frames.size(); ++i)
      EXPECT_EQ(read_test_frame_number(video.frames[i]), expected_frames[i]);
    std::filesystem::remove(path);
  }
}

TEST(Muxer, CloseIsIdempotentAndWritesAfterCloseFail) {
  codec::StreamInfo info;
  const std::vector<codec::CodedPicture> pictures = encode({"I-only", 1, 1}, codec::VideoStandard::mpeg2, &info);
  const std::filesystem::path path = temporary_path("closed.mkv");
  Muxer muxer({.path = path.string()}, info);
  muxer.write(pictures[0]);
  muxer.close();
  muxer.close();
  EXPECT_THROW(muxer.write(pictures[1]), MuxError);
  EXPECT_EQ(decode_video_file(path.string()).size(), 1u);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace r2m::sink

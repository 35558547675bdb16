// The streaming nodes: mpeg_encode's MPEG-1 pictures in our in-memory MPEG-TS decode with
// libavformat; stream_bitrate passes a channel's target on, and mpeg_encode's live bitrate input
// follows it with a coarser qscale when it drops; stream_sink waits for the client and stops
// when it left.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "graph/harness.h"
#include "nodes/codec/mpeg_encode.h"
#include "nodes/codec/ffmpeg/coded_pictures_payload.h"
#include "nodes/image/images.h"
#include "nodes/sink/stream_channel.h"
#include "nodes/sink/stream_nodes.h"
#include "nodes/sink/stream_ts.h"
#include "nodes/sink/test_pattern.h"
#include "nodes/sink/video_decoder.h"

namespace r2m::sink {
namespace {

constexpr int kWidth = 128, kHeight = 96;

std::shared_ptr<const image::DisplayFrame> display_frame(int frame) {
  auto f = std::make_shared<image::DisplayFrame>();
  f->frame = frame;
  f->yuv = moving_test_frame(kWidth, kHeight, frame);
  return f;
}

graph::PipelineInfo pipeline_info(int frames) {
  graph::PipelineInfo info;
  info.width = kWidth;
  info.height = kHeight;
  info.fps = 30;
  info.first_frame = 0;
  info.last_frame = frames - 1;
  return info;
}

TEST(StreamTransport, CrcMatchesTheMpegSystemsCheckValue) {
  // The CRC-32/MPEG-2 check value of "123456789".
  const std::string text = "123456789";
  EXPECT_EQ(mpeg_crc32(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), 0x0376E6E7u);
}

// The streaming pipeline's encoder settings: MPEG-1, closed GOPs of I and P pictures.
std::map<std::string, std::string> mpeg1_stream(std::string gop, std::string bitrate) {
  return {{"standard", "mpeg1"}, {"bitrate", std::move(bitrate)}, {"gop.n", std::move(gop)}, {"gop.m", "1"},
          {"gop.closed", "true"}};
}

TEST(StreamTransport, EncodedFramesDecodeWithLibavformatInWholePackets) {
  const int frames = 20;
  graph::NodeHarness encode(codec::mpeg_encode_descriptor(), mpeg1_stream("10", "8e5"), pipeline_info(frames));
  std::vector<std::uint8_t> transport;
  std::optional<TransportStreamWriter> writer;
  std::vector<image::YuvFrame> sources;
  for (int frame = 0; frame < frames; ++frame) {
    auto input = display_frame(frame);
    sources.push_back(input->yuv);
    encode.set_input<image::DisplayFrame>("frame", input);
    encode.run(frame);
    const auto stream = encode.output<codec::CodedPictures>("stream");
    // One picture per frame, at once: I/P only, nothing waits for reordering.
    ASSERT_EQ(stream->pictures.size(), 1u);
    for (const codec::CodedPicture& picture : stream->pictures) {
      EXPECT_EQ(picture.picture_type, picture.display_index % 10 == 0 ? 'I' : 'P');
      EXPECT_EQ(picture.pts, picture.display_index);
      if (!writer) writer.emplace(stream->info);
      const std::size_t before = transport.size();
      writer->write(picture, transport);
      ASSERT_EQ((transport.size() - before) % TransportStreamWriter::kPacketSize, 0u);
      EXPECT_EQ(transport[before], 0x47);
    }
  }
  const auto path = std::filesystem::temp_directory_path() / "r2m_stream_test.ts";
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(transport.data()),
                                               static_cast<std::streamsize>(transport.size()));
  const DecodedVideo decoded = decode_video(path.string());
  std::filesystem::remove(path);
  EXPECT_TRUE(decoded.error_messages.empty()) << decoded.error_messages.front();
  EXPECT_EQ(decoded.container, "mpegts");
  EXPECT_EQ(decoded.codec, "mpeg1video");
  ASSERT_EQ(decoded.frames.size(), static_cast<std::size_t>(frames));
  for (int frame = 0; frame < frames; ++frame) {
    EXPECT_EQ(read_test_frame_number(decoded.frames[frame]), frame);
    EXPECT_GT(luma_psnr(sources[frame], decoded.frames[frame]), 25.0) << "frame " << frame;
  }
}

// Texture that costs bits at any quantiser: deterministic noise that moves with the frame.
std::shared_ptr<const image::DisplayFrame> busy_frame(int frame) {
  auto f = std::make_shared<image::DisplayFrame>();
  f->frame = frame;
  f->yuv = moving_test_frame(kWidth, kHeight, frame);
  std::uint32_t state = 12345u + 7919u * static_cast<std::uint32_t>(frame);
  for (std::uint8_t& y : f->yuv.y) {
    state = state * 1664525u + 1013904223u;
    y = static_cast<std::uint8_t>(std::clamp(static_cast<int>(y) + static_cast<int>(state >> 27) - 16, 16, 235));
  }
  return f;
}

TEST(StreamBitrate, PassesTheChannelTargetOnWithinItsLimits) {
  auto channel = std::make_shared<StreamChannel>();
  graph::Services services;
  services.provide(channel);
  graph::NodeHarness rate(stream_bitrate_descriptor(), {{"bitrate", "7e5"}, {"max_bitrate", "1e6"}}, pipeline_info(4),
                          nullptr, {}, &services);
  auto target_at = [&](int frame) {
    rate.run(frame);
    return rate.output<codec::TargetBitrate>("bitrate")->bits_per_second;
  };
  EXPECT_EQ(target_at(0), 7e5);  // no target set yet: the fallback
  channel->set_bitrate_target(3e5);
  EXPECT_EQ(target_at(1), 3e5);
  channel->set_bitrate_target(5e6);
  EXPECT_EQ(target_at(2), 1e6);
  // 128x96 is 48 macroblocks: the floor is 256 bit/s each, above min_bitrate's 5e4.
  channel->set_bitrate_target(1e3);
  EXPECT_EQ(target_at(3), 5e4);
}

TEST(StreamBitrate, WithoutAChannelPassesItsOwnBitrate) {
  graph::NodeHarness rate(stream_bitrate_descriptor(), {{"bitrate", "7e5"}}, pipeline_info(4));
  rate.run(0);
  EXPECT_EQ(rate.output<codec::TargetBitrate>("bitrate")->bits_per_second, 7e5);
}

TEST(StreamBitrate, LowersMpegEncodeQuantisationWhenTheTargetDrops) {
  auto channel = std::make_shared<StreamChannel>();
  graph::Services services;
  services.provide(channel);
  const int gop = 8;
  graph::NodeHarness rate(stream_bitrate_descriptor(), {}, pipeline_info(64), nullptr, {}, &services);
  graph::NodeHarness encode(codec::mpeg_encode_descriptor(), mpeg1_stream(std::to_string(gop), "3e5"), pipeline_info(64));
  auto mean_qscale_over_gop = [&](int first) {
    double sum = 0, bits = 0;
    for (int frame = first; frame < first + gop; ++frame) {
      rate.run(frame);
      encode.set_input<codec::TargetBitrate>("bitrate", rate.output<codec::TargetBitrate>("bitrate"));
      encode.set_input<image::DisplayFrame>("frame", busy_frame(frame));
      encode.run(frame);
      const auto stream = encode.output<codec::CodedPictures>("stream");
      for (const auto& picture : stream->pictures) {
        sum += picture.quantiser_scale;
        bits += 8.0 * picture.bytes.size();
      }
    }
    return std::pair{sum / gop, bits / gop * 30};
  };
  channel->set_bitrate_target(3e5);
  mean_qscale_over_gop(0);
  const auto [generous_qscale, generous_rate] = mean_qscale_over_gop(gop);
  channel->set_bitrate_target(1e5);
  mean_qscale_over_gop(2 * gop);  // the rate control and its buffer settle over this GOP
  const auto [starved_qscale, starved_rate] = mean_qscale_over_gop(3 * gop);
  EXPECT_GT(starved_qscale, generous_qscale + 4.0);
  // CBR at the live target, not the starting one, within what the VBV (one second at the
  // starting rate) lets one GOP borrow or save.
  EXPECT_NEAR(starved_rate, 1e5, 4e4);
  EXPECT_LT(starved_rate, 0.5 * generous_rate);
}

TEST(StreamChannel, RoomIsLimitedByFramesAndBitsButOneFrameMayAlwaysGo) {
  StreamChannel channel;
  StreamFrameReport report;
  report.bits = 800;
  channel.set_in_flight_limits(5, 1000);
  EXPECT_TRUE(channel.has_room(3));
  channel.deliver({}, report);
  EXPECT_TRUE(channel.has_room(3)) << "800 of 1000 bits";
  channel.deliver({}, report);
  EXPECT_FALSE(channel.has_room(3)) << "1600 of 1000 bits";
  channel.acknowledge(2, 1600);
  channel.set_in_flight_limits(5, 10);
  EXPECT_TRUE(channel.has_room(3)) << "nothing in flight: a frame larger than the budget still goes";
  channel.set_in_flight_limits(2, 1 << 20);
  channel.deliver({}, report);
  channel.deliver({}, report);
  EXPECT_FALSE(channel.has_room(3)) << "the server's frame limit";
  channel.set_in_flight_limits(8, 1 << 20);
  EXPECT_TRUE(channel.has_room(3));
  EXPECT_FALSE(channel.has_room(2)) << "the sink's own limit";
  EXPECT_EQ(channel.bits_in_flight(), 1600);
}

TEST(StreamSink, WaitsForAcknowledgementsAndStopsWhenTheClientLeaves) {
  auto channel = std::make_shared<StreamChannel>();
  graph::Services services;
  services.provide(channel);
  std::atomic<int> delivered{0};
  graph::NodeHarness encode(codec::mpeg_encode_descriptor(), mpeg1_stream("5", "8e5"), pipeline_info(10));
  graph::NodeHarness sink(stream_sink_descriptor(), {{"max_in_flight", "2"}, {"realtime", "false"}}, pipeline_info(10),
                          nullptr, {}, &services);
  int next_report = 0;
  channel->set_consumer([&](std::vector<std::uint8_t> bytes, const StreamFrameReport& report) {
    EXPECT_EQ(bytes.size() % 188, 0u);
    EXPECT_EQ(report.frame, next_report++);
    ++delivered;
  });
  auto run_frame = [&](int frame) {
    encode.set_input<image::DisplayFrame>("frame", display_frame(frame));
    encode.run(frame);
    sink.set_input<codec::CodedPictures>("stream", encode.output<codec::CodedPictures>("stream"));
    sink.run(frame);
  };
  run_frame(0);
  run_frame(1);
  EXPECT_EQ(channel->frames_in_flight(), 2);
  std::thread acknowledger([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    channel->acknowledge(1, 0);
  });
  run_frame(2);  // waits for the acknowledgement
  acknowledger.join();
  EXPECT_EQ(delivered.load(), 3);
  channel->close();
  EXPECT_THROW(run_frame(3), std::exception);
  EXPECT_EQ(delivered.load(), 3);
}

TEST(StreamSink, RefusesToStartWithoutAChannel) {
  EXPECT_THROW(graph::NodeHarness(stream_sink_descriptor(), {}, pipeline_info(10)), graph::NodeError);
}

}  // namespace
}  // namespace r2m::sink

// The streaming nodes: mpeg_encode's MPEG-1 pictures in the in-memory MPEG-TS that stream_sink
// sends demux to the same elementary stream and decode with libavformat, laid out as a live
// client's demuxer needs; stream_bitrate passes a channel's target on, and mpeg_encode's live
// bitrate input follows it with a coarser qscale when it drops; stream_sink waits for the
// client and stops when it left.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

extern "C" {
#include <libavformat/avformat.h>
}

#include "graph/harness.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/codec/mpeg_encode.h"
#include "nodes/image/image_payloads.h"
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

// The streaming pipeline's encoder settings: MPEG-1, closed GOPs of I and P pictures.
std::map<std::string, std::string> mpeg1_stream(std::string gop, std::string bitrate) {
  return {{"standard", "mpeg1"}, {"bitrate", std::move(bitrate)}, {"gop.n", std::move(gop)}, {"gop.m", "1"},
          {"gop.closed", "true"}};
}

// One frame's TS bytes as the sink delivers them, beside the picture they carry.
struct MuxedPicture {
  codec::CodedPicture picture;
  std::vector<std::uint8_t> transport;
};

// mpeg_encode's pictures for `frames` frames of the moving test pattern through one writer.
std::vector<MuxedPicture> mux_test_stream(int frames, const std::string& gop, std::vector<image::YuvFrame>* sources = nullptr) {
  graph::NodeHarness encode(codec::mpeg_encode_descriptor(), mpeg1_stream(gop, "8e5"), pipeline_info(frames));
  std::optional<TransportStreamWriter> writer;
  std::vector<MuxedPicture> muxed;
  for (int frame = 0; frame < frames; ++frame) {
    auto input = display_frame(frame);
    if (sources) sources->push_back(input->yuv);
    encode.set_input<image::DisplayFrame>("frame", input);
    encode.run(frame);
    const auto stream = encode.output<codec::CodedPictures>("stream");
    if (!writer) writer.emplace(stream->info);
    for (const codec::CodedPicture& picture : stream->pictures) {
      muxed.push_back({picture, {}});
      writer->write(picture, muxed.back().transport);
    }
  }
  return muxed;
}

std::filesystem::path write_transport(const std::vector<MuxedPicture>& muxed, const std::string& name) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream file(path, std::ios::binary);
  for (const MuxedPicture& m : muxed)
    file.write(reinterpret_cast<const char*>(m.transport.data()), static_cast<std::streamsize>(m.transport.size()));
  return path;
}

// The PES payloads of the file's video stream as libavformat's demuxer reads them, unparsed.
std::vector<std::vector<std::uint8_t>> demux_pes_payloads(const std::filesystem::path& path) {
  AVFormatContext* format = avformat_alloc_context();
  format->flags |= AVFMT_FLAG_NOPARSE;
  if (avformat_open_input(&format, path.c_str(), nullptr, nullptr) < 0) throw std::runtime_error("cannot open " + path.string());
  std::vector<std::vector<std::uint8_t>> payloads;
  AVPacket* packet = av_packet_alloc();
  while (av_read_frame(format, packet) >= 0) {
    payloads.emplace_back(packet->data, packet->data + packet->size);
    av_packet_unref(packet);
  }
  av_packet_free(&packet);
  avformat_close_input(&format);
  return payloads;
}

TEST(StreamTransport, EncodedFramesDecodeWithLibavformatInWholePackets) {
  const int frames = 20;
  std::vector<image::YuvFrame> sources;
  const std::vector<MuxedPicture> muxed = mux_test_stream(frames, "10", &sources);
  // One picture per frame, at once: I/P only, nothing waits for reordering.
  ASSERT_EQ(muxed.size(), static_cast<std::size_t>(frames));
  for (const MuxedPicture& m : muxed) {
    EXPECT_EQ(m.picture.picture_type, m.picture.display_index % 10 == 0 ? 'I' : 'P');
    EXPECT_EQ(m.picture.pts, m.picture.display_index);
    ASSERT_FALSE(m.transport.empty()) << "picture " << m.picture.display_index << " was not flushed when written";
    ASSERT_EQ(m.transport.size() % TransportStreamWriter::kPacketSize, 0u);
    EXPECT_EQ(m.transport[0], 0x47);
  }
  const auto path = write_transport(muxed, "r2m_stream_test.ts");
  const DecodedVideo decoded = decode_video(path.string());
  // The elementary stream arrives as it left the encoder: one PES per picture, byte for byte.
  const std::vector<std::vector<std::uint8_t>> payloads = demux_pes_payloads(path);
  std::filesystem::remove(path);
  ASSERT_EQ(payloads.size(), muxed.size());
  for (std::size_t i = 0; i < muxed.size(); ++i) EXPECT_TRUE(payloads[i] == muxed[i].picture.bytes) << "picture " << i;
  EXPECT_TRUE(decoded.error_messages.empty()) << decoded.error_messages.front();
  EXPECT_EQ(decoded.container, "mpegts");
  EXPECT_EQ(decoded.codec, "mpeg1video");
  ASSERT_EQ(decoded.frames.size(), static_cast<std::size_t>(frames));
  for (int frame = 0; frame < frames; ++frame) {
    EXPECT_EQ(read_test_frame_number(decoded.frames[frame]), frame);
    EXPECT_GT(luma_psnr(sources[frame], decoded.frames[frame]), 25.0) << "frame " << frame;
  }
}

std::int64_t read_timestamp(const std::uint8_t* p) {
  return (static_cast<std::int64_t>((p[0] >> 1) & 0x7) << 30) | (p[1] << 22) | ((p[2] >> 1) << 15) | (p[3] << 7) | (p[4] >> 1);
}

// What a live client's demuxer relies on, packet by packet (JSMpeg reads no PAT or PMT and
// ends a picture at its PES length or at a stuffed packet): every frame's message is one
// PES on the video PID, with its length, a PCR in its first packet 100 ms behind the DTS,
// stuffing only in its last packet; the tables come before I-pictures only.
TEST(StreamTransport, EachPictureIsOneCompletePesWithAClockAndTablesBeforeIPictures) {
  const std::vector<MuxedPicture> muxed = mux_test_stream(12, "5");
  std::map<int, int> continuity;
  std::int64_t first_pts = -1;
  for (const MuxedPicture& m : muxed) {
    SCOPED_TRACE("picture " + std::to_string(m.picture.display_index));
    const std::vector<std::uint8_t>& ts = m.transport;
    ASSERT_EQ(ts.size() % TransportStreamWriter::kPacketSize, 0u);
    std::set<int> table_pids;
    std::vector<const std::uint8_t*> video;
    for (std::size_t at = 0; at < ts.size(); at += TransportStreamWriter::kPacketSize) {
      const std::uint8_t* p = ts.data() + at;
      ASSERT_EQ(p[0], 0x47);
      const int pid = ((p[1] & 0x1f) << 8) | p[2];
      if (continuity.count(pid)) {
        EXPECT_EQ(p[3] & 0x0f, (continuity[pid] + 1) & 0x0f) << "PID " << pid;
      }
      continuity[pid] = p[3] & 0x0f;
      if (pid == TransportStreamWriter::kVideoPid) video.push_back(p);
      else table_pids.insert(pid);
    }
    if (m.picture.picture_type == 'I') {
      EXPECT_TRUE(table_pids.count(0) && table_pids.count(TransportStreamWriter::kPmtPid)) << "PAT and PMT";
      table_pids.erase(0x11);  // the SDT, at the start
      EXPECT_EQ(table_pids.size(), 2u);
      EXPECT_TRUE(ts[1] & 0x40 && ((ts[1] & 0x1f) << 8 | ts[2]) != TransportStreamWriter::kVideoPid) << "tables first";
    } else {
      EXPECT_TRUE(table_pids.empty());
    }
    ASSERT_FALSE(video.empty());
    std::size_t payload_bytes = 0;
    std::int64_t pes_length = -1, pcr = -1, pts = -1, dts = -1;
    for (std::size_t i = 0; i < video.size(); ++i) {
      const std::uint8_t* p = video[i];
      const bool start = p[1] & 0x40;
      EXPECT_EQ(start, i == 0) << "packet " << i;
      const bool adaptation = p[3] & 0x20;
      const int adaptation_bytes = adaptation ? 1 + p[4] : 0;
      const std::uint8_t* payload = p + 4 + adaptation_bytes;
      if (i == 0) {
        ASSERT_TRUE(adaptation && p[4] >= 7 && (p[5] & 0x10)) << "a PCR in the first packet";
        pcr = (static_cast<std::int64_t>(p[6]) << 25) | (p[7] << 17) | (p[8] << 9) | (p[9] << 1) | (p[10] >> 7);
        ASSERT_TRUE(payload[0] == 0 && payload[1] == 0 && payload[2] == 1 && payload[3] == 0xe0);
        pes_length = (payload[4] << 8) | payload[5];
        pts = read_timestamp(payload + 9);
        dts = (payload[7] & 0x40) ? read_timestamp(payload + 14) : pts;
        payload_bytes += static_cast<std::size_t>(p + TransportStreamWriter::kPacketSize - payload) - 6;
      } else {
        EXPECT_TRUE(!adaptation || i + 1 == video.size()) << "stuffing only in the last packet, packet " << i;
        payload_bytes += static_cast<std::size_t>(p + TransportStreamWriter::kPacketSize - payload);
      }
    }
    EXPECT_EQ(pes_length, static_cast<std::int64_t>(payload_bytes)) << "the PES length ends the picture at its last byte";
    EXPECT_EQ(dts - pcr, 9000) << "the clock runs 100 ms ahead of decoding";
    if (first_pts < 0) first_pts = pts - 3000 * m.picture.pts;
    EXPECT_EQ(pts, first_pts + 3000 * m.picture.pts) << "90 kHz at 30 fps";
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

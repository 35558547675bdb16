#include "nodes/sink/video_decoder.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include <fmt/format.h>

#include "nodes/codec/ffmpeg/av_error.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libswscale/swscale.h>
}

namespace r2m::sink {
namespace {

using codec::av_error_text;

// av_log has one process-wide callback. Install ours once; it records messages for the
// thread that is decoding (libav logs on the caller's thread with threads=1) and hands
// everything else to the default logger.
thread_local std::vector<std::string>* recorded_errors = nullptr;

void recording_log_callback(void* context, int level, const char* format, va_list arguments) {
  if (recorded_errors != nullptr && level <= AV_LOG_ERROR) {
    char line[1024];
    int print_prefix = 1;
    va_list copy;
    va_copy(copy, arguments);
    av_log_format_line2(context, level, format, copy, line, sizeof line, &print_prefix);
    va_end(copy);
    std::string message(line);
    while (!message.empty() && (message.back() == '\n' || message.back() == '\r')) message.pop_back();
    recorded_errors->push_back(std::move(message));
    return;
  }
  av_log_default_callback(context, level, format, arguments);
}

void install_log_hook() {
  static std::once_flag installed;
  std::call_once(installed, [] { av_log_set_callback(recording_log_callback); });
}

struct RecordErrorsInto {
  explicit RecordErrorsInto(std::vector<std::string>& sink) : previous(recorded_errors) { recorded_errors = &sink; }
  ~RecordErrorsInto() { recorded_errors = previous; }
  std::vector<std::string>* previous;
};

struct DecoderState {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVPacket* packet = nullptr;
  AVFrame* frame = nullptr;
  SwsContext* converter = nullptr;
  ~DecoderState() {
    sws_freeContext(converter);
    av_frame_free(&frame);
    av_packet_free(&packet);
    avcodec_free_context(&codec);
    avformat_close_input(&format);
  }
};

void copy_plane(const std::uint8_t* source, int stride, int width, int height, std::vector<std::uint8_t>& plane) {
  for (int row = 0; row < height; ++row)
    std::memcpy(plane.data() + static_cast<std::size_t>(row) * width, source + static_cast<std::ptrdiff_t>(row) * stride,
                static_cast<std::size_t>(width));
}

image::YuvFrame to_yuv_frame(DecoderState& state, const AVFrame* frame) {
  image::YuvFrame out(frame->width, frame->height);
  const AVFrame* planar = frame;
  AVFrame* converted = nullptr;
  if (frame->format != AV_PIX_FMT_YUV420P) {
    state.converter = sws_getCachedContext(state.converter, frame->width, frame->height,
                                           static_cast<AVPixelFormat>(frame->format), frame->width, frame->height,
                                           AV_PIX_FMT_YUV420P, SWS_BICUBIC | SWS_BITEXACT, nullptr, nullptr, nullptr);
    converted = av_frame_alloc();
    if (state.converter == nullptr || converted == nullptr) {
      av_frame_free(&converted);
      throw std::runtime_error("cannot convert the decoded pixel format to 4:2:0");
    }
    converted->format = AV_PIX_FMT_YUV420P;
    converted->width = frame->width;
    converted->height = frame->height;
    if (av_frame_get_buffer(converted, 0) < 0) {
      av_frame_free(&converted);
      throw std::runtime_error("out of memory converting a decoded frame");
    }
    sws_scale(state.converter, frame->data, frame->linesize, 0, frame->height, converted->data, converted->linesize);
    planar = converted;
  }
  copy_plane(planar->data[0], planar->linesize[0], out.width, out.height, out.y);
  copy_plane(planar->data[1], planar->linesize[1], out.chroma_width(), out.chroma_height(), out.cb);
  copy_plane(planar->data[2], planar->linesize[2], out.chroma_width(), out.chroma_height(), out.cr);
  av_frame_free(&converted);
  return out;
}

void receive_frames(DecoderState& state, AVRational time_base, DecodedVideo& video) {
  for (;;) {
    const int received = avcodec_receive_frame(state.codec, state.frame);
    if (received == AVERROR(EAGAIN) || received == AVERROR_EOF) return;
    if (received < 0) {
      video.error_messages.push_back("decoding failed: " + av_error_text(received));
      return;
    }
    video.frames.push_back(to_yuv_frame(state, state.frame));
    const std::int64_t timestamp = state.frame->best_effort_timestamp;
    video.timestamps_seconds.push_back(timestamp == AV_NOPTS_VALUE ? std::nan("") : static_cast<double>(timestamp) * av_q2d(time_base));
    av_frame_unref(state.frame);
  }
}

}  // namespace

DecodedVideo decode_video(const std::string& path) {
  install_log_hook();
  DecodedVideo video;
  RecordErrorsInto record(video.error_messages);
  DecoderState state;

  const int opened = avformat_open_input(&state.format, path.c_str(), nullptr, nullptr);
  if (opened < 0) throw std::runtime_error(fmt::format("cannot open '{}': {}", path, av_error_text(opened)));
  const int probed = avformat_find_stream_info(state.format, nullptr);
  if (probed < 0) throw std::runtime_error(fmt::format("cannot read stream info of '{}': {}", path, av_error_text(probed)));
  const AVCodec* decoder = nullptr;
  const int stream_index = av_find_best_stream(state.format, AVMEDIA_TYPE_VIDEO, -1, -1, &decoder, 0);
  if (stream_index < 0 || decoder == nullptr) throw std::runtime_error(fmt::format("'{}' has no decodable video stream", path));
  video.container = state.format->iformat->name;
  video.codec = decoder->name;

  state.codec = avcodec_alloc_context3(decoder);
  state.packet = av_packet_alloc();
  state.frame = av_frame_alloc();
  if (state.codec == nullptr || state.packet == nullptr || state.frame == nullptr)
    throw std::runtime_error("out of memory decoding " + path);
  avcodec_parameters_to_context(state.codec, state.format->streams[stream_index]->codecpar);
  state.codec->thread_count = 1;
  state.codec->flags |= AV_CODEC_FLAG_BITEXACT;
  const int codec_opened = avcodec_open2(state.codec, decoder, nullptr);
  if (codec_opened < 0)
    throw std::runtime_error(fmt::format("cannot open the {} decoder for '{}': {}", decoder->name, path, av_error_text(codec_opened)));

  const AVRational time_base = state.format->streams[stream_index]->time_base;
  for (;;) {
    const int read = av_read_frame(state.format, state.packet);
    if (read == AVERROR_EOF) break;
    if (read < 0) {
      video.error_messages.push_back(fmt::format("reading '{}' failed: {}", path, av_error_text(read)));
      break;
    }
    if (state.packet->stream_index == stream_index) {
      const int sent = avcodec_send_packet(state.codec, state.packet);
      if (sent < 0 && sent != AVERROR(EAGAIN))
        video.error_messages.push_back(fmt::format("decoding a packet of '{}' failed: {}", path, av_error_text(sent)));
      receive_frames(state, time_base, video);
    }
    av_packet_unref(state.packet);
  }
  avcodec_send_packet(state.codec, nullptr);
  receive_frames(state, time_base, video);
  return video;
}

std::vector<image::YuvFrame> decode_video_file(const std::string& path) {
  DecodedVideo video = decode_video(path);
  if (!video.error_messages.empty()) {
    std::string message = fmt::format("decoding '{}' logged {} error(s):", path, video.error_messages.size());
    for (const std::string& error : video.error_messages) message += "\n  " + error;
    throw std::runtime_error(message);
  }
  return std::move(video.frames);
}

double luma_psnr(const image::YuvFrame& reference, const image::YuvFrame& test) {
  if (reference.width != test.width || reference.height != test.height || reference.y.size() != test.y.size())
    throw std::invalid_argument(fmt::format("luma_psnr of a {}x{} and a {}x{} frame", reference.width, reference.height,
                                            test.width, test.height));
  std::uint64_t squared_error = 0;
  for (std::size_t i = 0; i < reference.y.size(); ++i) {
    const int difference = static_cast<int>(reference.y[i]) - static_cast<int>(test.y[i]);
    squared_error += static_cast<std::uint64_t>(difference * difference);
  }
  if (squared_error == 0) return 100.0;
  const double mean_squared_error = static_cast<double>(squared_error) / static_cast<double>(reference.y.size());
  return std::min(100.0, 10.0 * std::log10(255.0 * 255.0 / mean_squared_error));
}

}  // namespace r2m::sink

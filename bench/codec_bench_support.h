#pragma once
// What the encoder benchmarks share (codec_encoder_bench on synthetic motion,
// codec_rendered_bench on rendered sequences): thread CPU clock, our encoder and FFmpeg's
// mpeg2video run on one thread over frames held in memory, luma PSNR of the decoded stream,
// and the BD-rate.
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/opt.h>
}

#include <malloc.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nodes/codec/mpeg_encoder.h"
#include "bench/machine.h"

namespace r2m::codec::bench {

// Thread CPU time: both encoders run on this thread, and other processes on a shared machine
// do not inflate it.
struct Clock {
  using time_point = std::chrono::duration<double>;
  static time_point now() {
    timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return time_point(t.tv_sec + t.tv_nsec * 1e-9);
  }
};

inline double seconds_since(Clock::time_point start) { return (Clock::now() - start).count(); }

using r2m::bench::cpu_model;

// Motion fields are megabytes each, allocated by the renderer's side and freed by the encoder;
// glibc's default would hand the top of the heap back to the kernel on every free (a brk
// syscall, then page faults on the next field). Both encoders run with trimming off.
inline void keep_heap_untrimmed() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

inline double luma_psnr(const image::YuvFrame& a, const std::uint8_t* b, int stride) {
  double squared = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      const int d = a.y[static_cast<std::size_t>(y) * a.width + x] - b[y * stride + x];
      squared += d * d;
    }
  const double mse = squared / (static_cast<double>(a.width) * a.height);
  return mse == 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 / mse);
}

// Times the motion source's answers so they can be taken out of the encoder's time: they
// are the renderer's work (or, for cached sequences, reading them back).
class TimedMotion : public camera::MotionSource {
 public:
  TimedMotion(std::shared_ptr<camera::MotionSource> inner, double& seconds) : inner_(std::move(inner)), seconds_(seconds) {}
  int frame() const override { return inner_->frame(); }
  const std::vector<float>& view_depth() const override { return inner_->view_depth(); }
  camera::MotionField toward(int reference, const camera::MotionSource* source) const override {
    const auto start = Clock::now();
    const auto* timed = dynamic_cast<const TimedMotion*>(source);
    auto field = inner_->toward(reference, timed ? timed->inner_.get() : source);
    seconds_ += seconds_since(start);
    return field;
  }
  void toward_rows(int reference, int row_step, const camera::MotionSource* source,
                   camera::SampledMotionField& field) const override {
    const auto start = Clock::now();
    const auto* timed = dynamic_cast<const TimedMotion*>(source);
    inner_->toward_rows(reference, row_step, timed ? timed->inner_.get() : source, field);
    seconds_ += seconds_since(start);
  }

 private:
  std::shared_ptr<camera::MotionSource> inner_;
  double& seconds_;
};

struct RatePoint {
  int qscale = 0;  // quantiser_scale
  double kbps = 0;
  double psnr = 0;
  double fps = 0;
  // Per picture type (I, P, B): bits and summed luma PSNR over the pictures of that type.
  std::array<double, 3> type_bits{};
  std::array<double, 3> type_psnr{};
  std::array<int, 3> type_count{};
};

// The GOP both encoders code (N=12, M=3 from the first frame): 0 I, 1 P, 2 B.
inline int picture_type_index(char type) { return type == 'I' ? 0 : type == 'P' ? 1 : 2; }
inline int gop_type_index(int display) { return display % 12 == 0 ? 0 : display % 3 == 0 ? 1 : 2; }

using Frames = std::vector<std::shared_ptr<image::YuvFrame>>;
using MotionOf = std::function<std::shared_ptr<camera::MotionSource>(int frame)>;

// N=12, M=3 at constant quantiser_scale, 30 fps (the rate the kbit/s figures assume).
inline RatePoint run_ours(const Frames& frames, const MotionOf& motion_of, int qscale, int candidates, bool refinement,
                          bool publish_luma_dct = true, bool publish_dequantised = true) {
  EncoderSettings settings;
  settings.width = frames[0]->width;
  settings.height = frames[0]->height;
  settings.gop_size = 12;
  settings.anchor_distance = 3;
  settings.qscale = qscale;
  settings.motion_candidates = candidates;
  settings.half_pel_refinement = refinement;
  settings.publish_luma_dct = publish_luma_dct;
  settings.publish_dequantised = publish_dequantised;
  MpegEncoder encoder(settings);
  double motion_seconds = 0;
  std::size_t bytes = 0;
  double psnr = 0;
  int pictures = 0;
  RatePoint per_type;
  const auto start = Clock::now();
  auto take = [&](const PushResult& result) {
    for (const auto& picture : result.pictures) {
      bytes += picture.bytes.size();
      psnr += picture.psnr_y;
      ++pictures;
      const int type = picture_type_index(picture.picture_type);
      per_type.type_bits[type] += picture.bytes.size() * 8.0;
      per_type.type_psnr[type] += picture.psnr_y;
      ++per_type.type_count[type];
    }
  };
  for (std::size_t i = 0; i < frames.size(); ++i) {
    auto motion = std::make_shared<TimedMotion>(motion_of(static_cast<int>(i)), motion_seconds);
    take(encoder.push(static_cast<int>(i), frames[i], motion));
  }
  take(encoder.flush());
  const double seconds = seconds_since(start) - motion_seconds;
  RatePoint point = per_type;
  point.qscale = qscale;
  point.kbps = bytes * 8.0 / frames.size() * 30.0 / 1000.0;
  point.psnr = psnr / pictures;
  point.fps = frames.size() / seconds;
  return point;
}

// libavcodec's mpeg2video, one thread, the same GOP and B-pictures, scene cuts off; its
// PSNR from decoding the stream (display order).
inline RatePoint run_ffmpeg(const Frames& frames, int qscale, bool zero_motion) {
  const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_MPEG2VIDEO);
  AVCodecContext* context = avcodec_alloc_context3(codec);
  context->width = frames[0]->width;
  context->height = frames[0]->height;
  context->time_base = {1, 30};
  context->framerate = {30, 1};
  context->pix_fmt = AV_PIX_FMT_YUV420P;
  context->gop_size = 12;
  context->max_b_frames = 2;
  context->thread_count = 1;
  // libavcodec's qscale is the quantiser_scale_code: quantiser_scale / 2 with the linear type.
  const int code = std::max(1, qscale / 2);
  context->flags |= AV_CODEC_FLAG_QSCALE;
  context->global_quality = code * FF_QP2LAMBDA;
  context->qmin = context->qmax = code;
  av_opt_set_int(context, "sc_threshold", 1000000000, AV_OPT_SEARCH_CHILDREN);
  if (zero_motion) av_opt_set(context, "motion_est", "zero", AV_OPT_SEARCH_CHILDREN);
  if (avcodec_open2(context, codec, nullptr) < 0) {
    std::fprintf(stderr, "cannot open mpeg2video\n");
    std::exit(1);
  }
  AVFrame* frame = av_frame_alloc();
  frame->format = AV_PIX_FMT_YUV420P;
  frame->width = context->width;
  frame->height = context->height;
  av_frame_get_buffer(frame, 32);
  AVPacket* packet = av_packet_alloc();
  std::vector<std::uint8_t> stream;
  double seconds = 0;
  RatePoint point;
  auto drain = [&] {
    while (avcodec_receive_packet(context, packet) == 0) {
      stream.insert(stream.end(), packet->data, packet->data + packet->size);
      point.type_bits[gop_type_index(static_cast<int>(packet->pts))] += packet->size * 8.0;
      av_packet_unref(packet);
    }
  };
  for (std::size_t i = 0; i < frames.size(); ++i) {
    av_frame_make_writable(frame);
    const auto& source = *frames[i];
    for (int plane = 0; plane < 3; ++plane) {
      const int w = plane ? source.width / 2 : source.width, h = plane ? source.height / 2 : source.height;
      const std::uint8_t* data = plane == 0 ? source.y.data() : plane == 1 ? source.cb.data() : source.cr.data();
      for (int y = 0; y < h; ++y) std::copy_n(data + y * w, w, frame->data[plane] + y * frame->linesize[plane]);
    }
    frame->pts = static_cast<std::int64_t>(i);
    frame->quality = context->global_quality;
    const auto start = Clock::now();
    avcodec_send_frame(context, frame);
    drain();
    seconds += seconds_since(start);
  }
  const auto start = Clock::now();
  avcodec_send_frame(context, nullptr);
  drain();
  seconds += seconds_since(start);

  const AVCodec* decoder_codec = avcodec_find_decoder(AV_CODEC_ID_MPEG2VIDEO);
  AVCodecContext* decoder = avcodec_alloc_context3(decoder_codec);
  decoder->thread_count = 1;
  avcodec_open2(decoder, decoder_codec, nullptr);
  AVCodecParserContext* parser = av_parser_init(AV_CODEC_ID_MPEG2VIDEO);
  AVFrame* decoded = av_frame_alloc();
  double psnr = 0;
  int count = 0;
  auto receive = [&] {
    while (avcodec_receive_frame(decoder, decoded) == 0) {
      if (count < static_cast<int>(frames.size())) {
        const double picture_psnr = luma_psnr(*frames[count], decoded->data[0], decoded->linesize[0]);
        psnr += picture_psnr;
        point.type_psnr[gop_type_index(count)] += picture_psnr;
        ++point.type_count[gop_type_index(count)];
      }
      ++count;
    }
  };
  const std::uint8_t* data = stream.data();
  int remaining = static_cast<int>(stream.size());
  while (remaining >= 0) {
    std::uint8_t* out = nullptr;
    int out_size = 0;
    const int used = av_parser_parse2(parser, decoder, &out, &out_size, remaining ? data : nullptr, remaining,
                                      AV_NOPTS_VALUE, AV_NOPTS_VALUE, 0);
    data += used;
    remaining -= used;
    if (out_size > 0) {
      packet->data = out;
      packet->size = out_size;
      avcodec_send_packet(decoder, packet);
      receive();
    }
    if (remaining == 0 && out_size == 0) break;
  }
  avcodec_send_packet(decoder, nullptr);
  receive();

  point.qscale = qscale;
  point.kbps = stream.size() * 8.0 / frames.size() * 30.0 / 1000.0;
  point.psnr = count > 0 ? psnr / std::min<int>(count, static_cast<int>(frames.size())) : 0;
  point.fps = frames.size() / seconds;
  av_parser_close(parser);
  av_frame_free(&decoded);
  avcodec_free_context(&decoder);
  av_packet_free(&packet);
  av_frame_free(&frame);
  avcodec_free_context(&context);
  return point;
}

// The mpeg2video options that decide bits besides GOP and qscale, as the opened encoder
// reports them (the bench leaves them at libavcodec's defaults), so the comparison says
// what it compares against (motion_est 1 is epzs; cmp 0 is SAD).
inline std::string ffmpeg_decision_options() {
  const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_MPEG2VIDEO);
  AVCodecContext* context = avcodec_alloc_context3(codec);
  std::string text;
  for (const char* name : {"motion_est", "mbd", "trellis", "intra_vlc", "cmp", "subcmp", "mbcmp", "dia_size", "last_pred",
                           "bidir_refine", "mpv_flags"}) {
    std::uint8_t* value = nullptr;
    if (av_opt_get(context, name, AV_OPT_SEARCH_CHILDREN, &value) >= 0 && value != nullptr) {
      text += (text.empty() ? "" : ", ") + std::string(name) + "=" + reinterpret_cast<const char*>(value);
      av_free(value);
    }
  }
  avcodec_free_context(&context);
  return text;
}

// Bjontegaard delta rate with piecewise-linear log-rate over PSNR (robust for few points):
// the mean relative rate difference of `test` against `anchor` over their common PSNR range.
inline double bd_rate(std::vector<RatePoint> anchor, std::vector<RatePoint> test) {
  auto by_psnr = [](const RatePoint& a, const RatePoint& b) { return a.psnr < b.psnr; };
  std::sort(anchor.begin(), anchor.end(), by_psnr);
  std::sort(test.begin(), test.end(), by_psnr);
  const double low = std::max(anchor.front().psnr, test.front().psnr);
  const double high = std::min(anchor.back().psnr, test.back().psnr);
  if (high <= low) return NAN;
  auto log_rate = [](const std::vector<RatePoint>& curve, double psnr) {
    for (std::size_t i = 1; i < curve.size(); ++i)
      if (psnr <= curve[i].psnr) {
        const double t = (psnr - curve[i - 1].psnr) / std::max(1e-9, curve[i].psnr - curve[i - 1].psnr);
        return std::log(curve[i - 1].kbps) * (1 - t) + std::log(curve[i].kbps) * t;
      }
    return std::log(curve.back().kbps);
  };
  const int steps = 200;
  double sum = 0;
  for (int i = 0; i <= steps; ++i) {
    const double psnr = low + (high - low) * i / steps;
    sum += log_rate(test, psnr) - log_rate(anchor, psnr);
  }
  return (std::exp(sum / (steps + 1)) - 1) * 100;
}

inline void print_curve(const char* name, const std::vector<RatePoint>& curve) {
  for (const auto& p : curve)
    std::printf("%-28s qscale %2d: %8.1f kbit/s  PSNR-Y %6.2f dB  %7.1f fps\n", name, p.qscale, p.kbps, p.psnr, p.fps);
}

// Where the bits go: per picture type, kbit per picture and mean luma PSNR.
inline void print_picture_types(const char* name, const RatePoint& p) {
  std::printf("%-28s qscale %2d:", name, p.qscale);
  for (int type = 0; type < 3; ++type)
    if (p.type_count[type] > 0)
      std::printf("  %c %7.1f kbit %6.2f dB", "IPB"[type], p.type_bits[type] / p.type_count[type] / 1000.0,
                  p.type_psnr[type] / p.type_count[type]);
  std::printf("\n");
}

inline double mean_fps(const std::vector<RatePoint>& curve) {
  double sum = 0;
  for (const auto& p : curve) sum += p.fps;
  return sum / curve.size();
}

}  // namespace r2m::codec::bench

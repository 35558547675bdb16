#include "nodes/codec/ffmpeg/ffmpeg_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "nodes/codec/ffmpeg/av_error.h"
#include "nodes/codec/mpeg_levels.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/frame.h>
#include <libavutil/opt.h>
}

namespace r2m::codec {
namespace {

const char* standard_name(VideoStandard standard) {
  return standard == VideoStandard::mpeg2 ? "MPEG-2" : "MPEG-1";
}

bool same_rate(std::int64_t a_num, std::int64_t a_den, std::int64_t b_num, std::int64_t b_den) {
  return a_num * b_den == b_num * a_den;
}

// MPEG-2 also codes frame_rate = table value * (ext_n + 1) / (ext_d + 1), ext_n < 4, ext_d < 32.
bool representable_frame_rate(VideoStandard standard, int numerator, int denominator) {
  for (const MpegFrameRate& rate : kMpegFrameRates) {
    if (same_rate(numerator, denominator, rate.numerator, rate.denominator)) return true;
    if (standard != VideoStandard::mpeg2) continue;
    for (int ext_n = 1; ext_n <= 4; ++ext_n)
      for (int ext_d = 1; ext_d <= 32; ++ext_d)
        if (same_rate(numerator, denominator, rate.numerator * ext_n, rate.denominator * ext_d))
          return true;
  }
  return false;
}

std::int64_t max_vbv_bits(const FfmpegEncoderSettings& s) {
  return s.standard == VideoStandard::mpeg2 ? mpeg2_level_for_size(s.width, s.height).max_vbv_bits
                                            : kMpeg1Limits.max_vbv_bits;
}

// vbv_delay is a 16-bit count of 90 kHz ticks, so a buffer may hold at most 65535/90000 s
// (about 0.73 s) of the stream.
std::int64_t longest_vbv_bits(std::int64_t bit_rate) { return bit_rate * 0xFFFF / 90000; }

std::int64_t vbv_bits_for(const FfmpegEncoderSettings& s) {
  if (s.vbv_buffer_bits > 0) return s.vbv_buffer_bits;
  return std::min(s.bit_rate / 2, max_vbv_bits(s));  // half a second, as broadcast encoders tend to
}

// Layout of AV_PKT_DATA_QUALITY_STATS (libavcodec/packet.h): int32 quality (lambda),
// uint8 picture type, uint8 error count, 2 reserved bytes, then that many uint64 errors.
struct QualityStats {
  int lambda = 0;
  AVPictureType picture_type = AV_PICTURE_TYPE_NONE;
  std::uint64_t luma_squared_error = 0;
  bool has_luma_error = false;
};

std::uint64_t read_little_endian(const std::uint8_t* bytes, int count) {
  std::uint64_t value = 0;
  for (int i = count - 1; i >= 0; --i) value = (value << 8) | bytes[i];
  return value;
}

QualityStats quality_stats_of(const AVPacket* packet) {
  QualityStats stats;
  size_t size = 0;
  const std::uint8_t* data = av_packet_get_side_data(packet, AV_PKT_DATA_QUALITY_STATS, &size);
  if (data == nullptr || size < 8) return stats;
  stats.lambda = static_cast<int>(static_cast<std::int32_t>(read_little_endian(data, 4)));
  stats.picture_type = static_cast<AVPictureType>(data[4]);
  if (data[5] >= 1 && size >= 16) {
    stats.luma_squared_error = read_little_endian(data + 8, 8);
    stats.has_luma_error = true;
  }
  return stats;
}

char picture_type_letter(AVPictureType type) {
  switch (type) {
    case AV_PICTURE_TYPE_I: return 'I';
    case AV_PICTURE_TYPE_P: return 'P';
    case AV_PICTURE_TYPE_B: return 'B';
    default: throw std::runtime_error(fmt::format("mpeg2video produced an unexpected picture type {}", static_cast<int>(type)));
  }
}

// A reconstruction identical to its source has no finite PSNR; report this ceiling instead so
// that the figure stays a number in stats.json.
constexpr double kIdenticalPsnr = 100.0;

}  // namespace

int quantiser_scale_code_for(VideoStandard standard, int qscale) {
  return standard == VideoStandard::mpeg2 ? qscale / 2 : qscale;
}

int quantiser_scale_from_code(VideoStandard standard, int code) {
  return standard == VideoStandard::mpeg2 ? code * 2 : code;
}

std::vector<SettingProblem> validate(const FfmpegEncoderSettings& s) {
  std::vector<SettingProblem> errors;
  const char* standard = standard_name(s.standard);
  if (s.width <= 0 || s.height <= 0 || s.width % 16 != 0 || s.height % 16 != 0)
    errors.push_back({"size", fmt::format("width and height must be positive multiples of 16 (whole macroblocks), got {}x{}",
                                 s.width, s.height)});
  if (s.standard == VideoStandard::mpeg2 && (s.width > 1920 || s.height > 1152))
    errors.push_back({"size", fmt::format("MPEG-2 Main Profile allows at most 1920x1152, got {}x{}", s.width, s.height)});
  if (s.standard == VideoStandard::mpeg1 && (s.width > 4095 || s.height > 4095))
    errors.push_back({"size", fmt::format("MPEG-1 allows at most 4095x4095, got {}x{}", s.width, s.height)});
  if (s.fps_numerator <= 0 || s.fps_denominator <= 0)
    errors.push_back({"fps", fmt::format("fps must be positive, got {}/{}", s.fps_numerator, s.fps_denominator)});
  else if (!representable_frame_rate(s.standard, s.fps_numerator, s.fps_denominator))
    errors.push_back({"fps", fmt::format("{} cannot code a frame rate of {}/{} fps (use 24000/1001, 24, 25, 30000/1001, 30, 50, 60000/1001 or 60{})",
                                 standard, s.fps_numerator, s.fps_denominator,
                                 s.standard == VideoStandard::mpeg2 ? ", or one of them times n/d with n <= 4, d <= 32" : "")});
  if (s.gop_n < 1) errors.push_back({"gop.n", fmt::format("gop n must be at least 1, got {}", s.gop_n)});
  if (s.gop_m < 1) errors.push_back({"gop.m", fmt::format("gop m must be at least 1, got {}", s.gop_m)});
  if (s.gop_n >= 1 && s.gop_m > s.gop_n)
    errors.push_back({"gop.m", fmt::format("gop m ({}) must not exceed gop n ({})", s.gop_m, s.gop_n)});
  // mpegvideo_enc.c refuses more than 16 B-pictures in a row (MAX_B_FRAMES).
  if (s.gop_m > 17) errors.push_back({"gop.m", fmt::format("gop m must be at most 17 (16 B-pictures), got {}", s.gop_m)});
  if (s.bit_rate < 0) errors.push_back({"bitrate", fmt::format("bitrate must not be negative, got {}", s.bit_rate)});
  if (s.bit_rate == 0) {
    if (s.standard == VideoStandard::mpeg2 && (s.qscale < 2 || s.qscale > 62 || s.qscale % 2 != 0))
      errors.push_back({"qscale", fmt::format("qscale is the MPEG-2 quantiser_scale with the linear scale type: an even number from 2 to 62, got {}",
                                   s.qscale)});
    if (s.standard == VideoStandard::mpeg1 && (s.qscale < 1 || s.qscale > 31))
      errors.push_back({"qscale", fmt::format("qscale is the MPEG-1 quantizer_scale: 1 to 31, got {}", s.qscale)});
  } else if (s.bit_rate > 0) {
    const std::int64_t max_rate = s.standard == VideoStandard::mpeg2
                                      ? mpeg2_level_for_size(s.width, s.height).max_bit_rate
                                      : kMpeg1Limits.max_bit_rate;
    if (s.bit_rate > max_rate)
      errors.push_back({"bitrate", s.standard == VideoStandard::mpeg2
                           ? fmt::format("bitrate {} exceeds the {} level limit of {} bit/s for {}x{}", s.bit_rate,
                                         mpeg2_level_for_size(s.width, s.height).name, max_rate, s.width, s.height)
                           : fmt::format("bitrate {} exceeds MPEG-1's limit of {} bit/s", s.bit_rate, max_rate)});
    if (s.vbv_buffer_bits < 0)
      errors.push_back({"vbv_buffer", fmt::format("vbv_buffer (bits) must not be negative, got {}", s.vbv_buffer_bits)});
    else if (s.vbv_buffer_bits > max_vbv_bits(s))
      errors.push_back({"vbv_buffer", fmt::format("vbv_buffer (bits) {} exceeds the {} limit of {} bits", s.vbv_buffer_bits, standard,
                                   max_vbv_bits(s))});
    else if (s.vbv_buffer_bits > longest_vbv_bits(s.bit_rate))
      errors.push_back({"vbv_buffer", fmt::format("vbv_buffer (bits) {} holds more than the 0.728 s of stream that vbv_delay can express at {} bit/s (at most {})",
                                   s.vbv_buffer_bits, s.bit_rate, longest_vbv_bits(s.bit_rate))});
  }
  if (s.threads < 1) errors.push_back({"threads", fmt::format("threads must be at least 1, got {}", s.threads)});
  return errors;
}

struct FfmpegEncoder::Codec {
  AVCodecContext* context = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  ~Codec() {
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&context);
  }
};

FfmpegEncoder::FfmpegEncoder(const FfmpegEncoderSettings& settings) : settings_(settings), codec_(std::make_unique<Codec>()) {
  const std::vector<SettingProblem> errors = validate(settings_);
  if (!errors.empty()) {
    std::string message = "invalid ffmpeg encoder settings:";
    for (const SettingProblem& error : errors) message += "\n  " + error.setting + ": " + error.message;
    throw std::invalid_argument(message);
  }
  const bool mpeg2 = settings_.standard == VideoStandard::mpeg2;
  const AVCodec* encoder = avcodec_find_encoder(mpeg2 ? AV_CODEC_ID_MPEG2VIDEO : AV_CODEC_ID_MPEG1VIDEO);
  if (encoder == nullptr)
    throw std::runtime_error(fmt::format("libavcodec has no {} encoder", mpeg2 ? "mpeg2video" : "mpeg1video"));

  AVCodecContext* context = codec_->context = avcodec_alloc_context3(encoder);
  codec_->frame = av_frame_alloc();
  codec_->packet = av_packet_alloc();
  if (context == nullptr || codec_->frame == nullptr || codec_->packet == nullptr)
    throw std::runtime_error("out of memory allocating the ffmpeg encoder");

  context->width = settings_.width;
  context->height = settings_.height;
  context->pix_fmt = AV_PIX_FMT_YUV420P;
  // One tick per frame, so that packet timestamps are frame numbers.
  context->time_base = AVRational{settings_.fps_denominator, settings_.fps_numerator};
  context->framerate = AVRational{settings_.fps_numerator, settings_.fps_denominator};
  context->gop_size = settings_.gop_n;
  context->max_b_frames = settings_.gop_m - 1;
  context->flags |= AV_CODEC_FLAG_BITEXACT | AV_CODEC_FLAG_PSNR;
  if (settings_.closed_gop) context->flags |= AV_CODEC_FLAG_CLOSED_GOP;
  // Without B-pictures MPEG-2 can say so (low_delay in the sequence extension): decoders then
  // show each picture as soon as it is decoded, and decode time equals presentation time.
  if (mpeg2 && settings_.gop_m == 1) context->flags |= AV_CODEC_FLAG_LOW_DELAY;
  context->thread_count = settings_.threads;
  context->thread_type = FF_THREAD_SLICE;
  context->color_range = AVCOL_RANGE_MPEG;

  if (settings_.bit_rate == 0) {
    // Pin the quantiser for every picture type: qmin = qmax = the code, and the lambda the
    // rate control turns back into that code ((lambda * 139 + 2^13) >> 14 in update_qscale).
    const int code = quantiser_scale_code_for(settings_.standard, settings_.qscale);
    context->flags |= AV_CODEC_FLAG_QSCALE;
    context->global_quality = code * FF_QP2LAMBDA;
    context->qmin = code;
    context->qmax = code;
  } else {
    const std::int64_t vbv_bits = vbv_bits_for(settings_);
    context->bit_rate = settings_.bit_rate;
    context->rc_min_rate = settings_.bit_rate;
    context->rc_max_rate = settings_.bit_rate;
    context->rc_buffer_size = static_cast<int>(vbv_bits);
    context->rc_initial_buffer_occupancy = static_cast<int>(vbv_bits * 3 / 4);
    context->qmin = 1;
    context->qmax = 31;
  }

  auto set_option = [&](const char* name, const char* value) {
    const int result = av_opt_set(context, name, value, AV_OPT_SEARCH_CHILDREN);
    if (result < 0)
      throw std::runtime_error(fmt::format("ffmpeg encoder option {}={}: {}", name, value, av_error_text(result)));
  };
  set_option("motion_est", settings_.motion_estimation == MotionEstimation::epzs ? "epzs" : "zero");
  // Scene-cut detection would turn P-pictures into I-pictures and break the N/M structure the
  // comparison with mpeg_encode relies on.
  set_option("sc_threshold", "1000000000");

  const int opened = avcodec_open2(context, encoder, nullptr);
  if (opened < 0)
    throw std::runtime_error(fmt::format("cannot open the {} encoder: {}", encoder->name, av_error_text(opened)));

  info_.standard = settings_.standard;
  info_.width = settings_.width;
  info_.height = settings_.height;
  info_.fps_numerator = settings_.fps_numerator;
  info_.fps_denominator = settings_.fps_denominator;
  info_.bit_rate = settings_.bit_rate;
  info_.max_b_frames = settings_.gop_m - 1;
}

FfmpegEncoder::~FfmpegEncoder() = default;

CodedPictures FfmpegEncoder::push(std::int64_t frame_index, const image::YuvFrame& source) {
  if (flushed_) throw std::logic_error("FfmpegEncoder::push after flush");
  if (source.width != settings_.width || source.height != settings_.height)
    throw std::invalid_argument(fmt::format("frame {} is {}x{}, the encoder was set up for {}x{}", frame_index,
                                            source.width, source.height, settings_.width, settings_.height));
  if (first_frame_index_ < 0) {
    if (frame_index < 0) throw std::invalid_argument(fmt::format("frame index {} is negative", frame_index));
    first_frame_index_ = frame_index;
  } else if (frame_index <= last_frame_index_) {
    throw std::invalid_argument(fmt::format("frame index {} does not follow {}", frame_index, last_frame_index_));
  }
  last_frame_index_ = frame_index;

  AVFrame* frame = codec_->frame;
  if (frame->buf[0] == nullptr) {
    frame->format = AV_PIX_FMT_YUV420P;
    frame->width = settings_.width;
    frame->height = settings_.height;
    const int allocated = av_frame_get_buffer(frame, 0);
    if (allocated < 0) throw std::runtime_error("cannot allocate an encoder frame: " + av_error_text(allocated));
  }
  // The encoder keeps references to frames it holds back for B-pictures; this copies the
  // buffer only when one is still referenced.
  const int writable = av_frame_make_writable(frame);
  if (writable < 0) throw std::runtime_error("cannot make the encoder frame writable: " + av_error_text(writable));

  auto copy_plane = [](const std::vector<std::uint8_t>& plane, int width, int height, std::uint8_t* destination,
                       int stride) {
    for (int row = 0; row < height; ++row)
      std::memcpy(destination + static_cast<std::ptrdiff_t>(row) * stride, plane.data() + static_cast<std::size_t>(row) * width,
                  static_cast<std::size_t>(width));
  };
  copy_plane(source.y, source.width, source.height, frame->data[0], frame->linesize[0]);
  copy_plane(source.cb, source.chroma_width(), source.chroma_height(), frame->data[1], frame->linesize[1]);
  copy_plane(source.cr, source.chroma_width(), source.chroma_height(), frame->data[2], frame->linesize[2]);
  frame->pts = frame_index - first_frame_index_;
  frame->pict_type = AV_PICTURE_TYPE_NONE;
  frame->quality = codec_->context->global_quality;

  const int sent = avcodec_send_frame(codec_->context, frame);
  if (sent < 0) throw std::runtime_error(fmt::format("encoding frame {} failed: {}", frame_index, av_error_text(sent)));
  CodedPictures out;
  out.info = info_;
  receive_ready_pictures(out);
  return out;
}

CodedPictures FfmpegEncoder::flush() {
  CodedPictures out;
  out.info = info_;
  if (flushed_) return out;
  flushed_ = true;
  const int sent = avcodec_send_frame(codec_->context, nullptr);
  if (sent < 0) throw std::runtime_error("flushing the encoder failed: " + av_error_text(sent));
  receive_ready_pictures(out);
  return out;
}

void FfmpegEncoder::receive_ready_pictures(CodedPictures& out) {
  AVPacket* packet = codec_->packet;
  for (;;) {
    const int received = avcodec_receive_packet(codec_->context, packet);
    if (received == AVERROR(EAGAIN) || received == AVERROR_EOF) return;
    if (received < 0) throw std::runtime_error("receiving a coded picture failed: " + av_error_text(received));

    const QualityStats stats = quality_stats_of(packet);
    CodedPicture picture;
    picture.pts = packet->pts;
    picture.dts = packet->dts;
    picture.display_index = static_cast<int>(packet->pts + first_frame_index_);
    picture.picture_type = picture_type_letter(stats.picture_type);
    // update_qscale's rounding, the same that picked the code written into the slices.
    const int code = std::clamp((stats.lambda * 139 + FF_LAMBDA_SCALE * 64) >> (FF_LAMBDA_SHIFT + 7),
                                codec_->context->qmin, codec_->context->qmax);
    picture.quantiser_scale = quantiser_scale_from_code(settings_.standard, code);
    if (stats.has_luma_error) {
      const double peak_energy = 255.0 * 255.0 * settings_.width * settings_.height;
      picture.psnr_y = stats.luma_squared_error == 0
                           ? kIdenticalPsnr
                           : std::min(kIdenticalPsnr, 10.0 * std::log10(peak_energy / static_cast<double>(stats.luma_squared_error)));
    }
    picture.bytes.assign(packet->data, packet->data + packet->size);
    out.pictures.push_back(std::move(picture));
    av_packet_unref(packet);
  }
}

}  // namespace r2m::codec

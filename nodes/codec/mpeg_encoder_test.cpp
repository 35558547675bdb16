// Conformance of r2m_codec's streams against libavcodec's decoder, and the encoder's API.
#include "nodes/codec/mpeg_encoder.h"

#include <gtest/gtest.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/log.h>
}

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include <tbb/global_control.h>

#include "nodes/codec/synthetic_sequence.h"

namespace r2m::codec {
namespace {

// ----- libavcodec decoding, failing on any error message --------------------------------

int g_decoder_errors = 0;
std::string g_last_decoder_error;

void log_callback(void*, int level, const char* format, va_list arguments) {
  if (level > AV_LOG_ERROR) return;
  char line[1024];
  std::vsnprintf(line, sizeof line, format, arguments);
  ++g_decoder_errors;
  g_last_decoder_error = line;
}

struct DecodedFrame {
  int width = 0, height = 0;
  std::vector<std::uint8_t> y, cb, cr;
};

// strict adds AV_EF_BITSTREAM, under which libavcodec also rejects legal zero stuffing after
// a picture's last slice (what CBR writes to keep the VBV from overflowing).
std::vector<DecodedFrame> decode(const std::vector<std::uint8_t>& stream, VideoStandard standard, bool strict = true,
                                 int idct_algorithm = FF_IDCT_SIMPLE) {
  av_log_set_callback(log_callback);
  g_decoder_errors = 0;
  const AVCodecID id = standard == VideoStandard::mpeg2 ? AV_CODEC_ID_MPEG2VIDEO : AV_CODEC_ID_MPEG1VIDEO;
  const AVCodec* codec = avcodec_find_decoder(id);
  AVCodecContext* context = avcodec_alloc_context3(codec);
  context->thread_count = 1;
  context->idct_algo = idct_algorithm;
  context->err_recognition = (strict ? AV_EF_BITSTREAM : 0) | AV_EF_BUFFER | AV_EF_EXPLODE;
  EXPECT_EQ(avcodec_open2(context, codec, nullptr), 0);
  AVCodecParserContext* parser = av_parser_init(id);
  AVPacket* packet = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  std::vector<DecodedFrame> frames;

  auto receive = [&] {
    while (avcodec_receive_frame(context, frame) == 0) {
      DecodedFrame out;
      out.width = frame->width;
      out.height = frame->height;
      for (int plane = 0; plane < 3; ++plane) {
        const int w = plane == 0 ? frame->width : frame->width / 2;
        const int h = plane == 0 ? frame->height : frame->height / 2;
        auto& target = plane == 0 ? out.y : plane == 1 ? out.cb : out.cr;
        target.resize(static_cast<std::size_t>(w) * h);
        for (int row = 0; row < h; ++row)
          std::copy_n(frame->data[plane] + row * frame->linesize[plane], w, target.data() + row * w);
      }
      frames.push_back(std::move(out));
    }
  };
  const std::uint8_t* data = stream.data();
  int remaining = static_cast<int>(stream.size());
  while (remaining > 0) {
    std::uint8_t* out_data = nullptr;
    int out_size = 0;
    const int used = av_parser_parse2(parser, context, &out_data, &out_size, data, remaining, AV_NOPTS_VALUE,
                                      AV_NOPTS_VALUE, 0);
    data += used;
    remaining -= used;
    if (out_size > 0) {
      packet->data = out_data;
      packet->size = out_size;
      EXPECT_EQ(avcodec_send_packet(context, packet), 0);
      receive();
    }
  }
  std::uint8_t* out_data = nullptr;
  int out_size = 0;
  av_parser_parse2(parser, context, &out_data, &out_size, nullptr, 0, AV_NOPTS_VALUE, AV_NOPTS_VALUE, 0);
  if (out_size > 0) {
    packet->data = out_data;
    packet->size = out_size;
    EXPECT_EQ(avcodec_send_packet(context, packet), 0);
    receive();
  }
  avcodec_send_packet(context, nullptr);
  receive();
  av_frame_free(&frame);
  av_packet_free(&packet);
  av_parser_close(parser);
  avcodec_free_context(&context);
  return frames;
}

double plane_psnr(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double squared = 0;
  for (std::size_t i = 0; i < a.size(); ++i) squared += (a[i] - b[i]) * (a[i] - b[i]);
  return squared == 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 * a.size() / squared);
}

// ----- encoding a synthetic sequence ---------------------------------------------------

struct Encoded {
  std::vector<std::uint8_t> stream;
  std::vector<CodedPicture> pictures;  // coded order
  std::map<int, std::shared_ptr<const image::YuvFrame>> reconstructions;  // by display index
  std::vector<std::shared_ptr<const LumaDct>> luma_dct;
  EncoderStatistics statistics;
};

Encoded encode(const EncoderSettings& settings, int frames, bool exact_motion = true,
               testing::SyntheticSequence sequence = {}) {
  sequence.width = settings.width;
  sequence.height = settings.height;
  MpegEncoder encoder(settings);
  Encoded out;
  auto take = [&](PushResult& result) {
    for (std::size_t i = 0; i < result.pictures.size(); ++i) {
      out.reconstructions[result.pictures[i].display_index] = result.reconstructions[i];
      out.stream.insert(out.stream.end(), result.pictures[i].bytes.begin(), result.pictures[i].bytes.end());
      out.pictures.push_back(std::move(result.pictures[i]));
    }
    out.stream.insert(out.stream.end(), result.end_of_sequence.begin(), result.end_of_sequence.end());
  };
  for (int frame = 0; frame < frames; ++frame) {
    PushResult result = encoder.push(frame, sequence.render(frame), sequence.motion(frame, exact_motion));
    EXPECT_TRUE(result.luma_dct != nullptr);
    if (result.luma_dct) {
      EXPECT_EQ(result.luma_dct->frame, frame);
    }
    out.luma_dct.push_back(result.luma_dct);
    take(result);
  }
  PushResult last = encoder.flush();
  take(last);
  out.statistics = encoder.statistics();
  return out;
}

// Decodes and compares every frame with the encoder's reconstruction.
// libavcodec's strict mode (AV_EF_BITSTREAM) counts any bits after a picture's last slice
// in the same packet as an error, which the mandatory sequence_end_code is; the test checks
// the end code is there and decodes the rest strictly.
std::vector<std::uint8_t> without_end_code(const std::vector<std::uint8_t>& stream) {
  const std::vector<std::uint8_t> end_code = {0x00, 0x00, 0x01, 0xB7};
  EXPECT_GE(stream.size(), 4u);
  EXPECT_TRUE(std::equal(end_code.begin(), end_code.end(), stream.end() - 4)) << "no sequence_end_code";
  return std::vector<std::uint8_t>(stream.begin(), stream.end() - 4);
}

void expect_conformant(const EncoderSettings& settings, const Encoded& encoded, int frames, bool bit_exact = true) {
  const bool strict = settings.rate_control == RateControlMode::constant_qscale;
  const auto decoded = decode(strict ? without_end_code(encoded.stream) : encoded.stream, settings.standard, strict);
  EXPECT_EQ(g_decoder_errors, 0) << "libavcodec: " << g_last_decoder_error;
  ASSERT_EQ(static_cast<int>(decoded.size()), frames);
  ASSERT_EQ(static_cast<int>(encoded.reconstructions.size()), frames);
  for (int i = 0; i < frames; ++i) {
    const auto& reconstruction = *encoded.reconstructions.at(i);
    ASSERT_EQ(decoded[i].width, settings.width);
    ASSERT_EQ(decoded[i].height, settings.height);
    const double psnr_y = plane_psnr(decoded[i].y, reconstruction.y);
    const double psnr_cb = plane_psnr(decoded[i].cb, reconstruction.cb);
    const double psnr_cr = plane_psnr(decoded[i].cr, reconstruction.cr);
    EXPECT_GE(std::min({psnr_y, psnr_cb, psnr_cr}), 50.0) << "frame " << i;
    if (bit_exact) {
      EXPECT_TRUE(decoded[i].y == reconstruction.y && decoded[i].cb == reconstruction.cb && decoded[i].cr == reconstruction.cr)
          << "frame " << i << " differs from libavcodec's decoding (PSNR " << psnr_y << " dB)";
    }
  }
}

EncoderSettings base_settings(int width = 128, int height = 96) {
  EncoderSettings settings;
  settings.width = width;
  settings.height = height;
  settings.qscale = 8;
  return settings;
}

std::string describe(const EncoderSettings& s) {
  return std::string(s.standard == VideoStandard::mpeg2 ? "MPEG-2 " : "MPEG-1 ") + std::to_string(s.width) + "x" +
         std::to_string(s.height) + " N=" + std::to_string(s.gop_size) + " M=" + std::to_string(s.anchor_distance) +
         (s.closed_gop ? " closed" : " open") + " qscale=" + std::to_string(s.qscale) +
         (s.nonlinear_qscale ? " nonlinear" : " linear");
}

// ----- tests ---------------------------------------------------------------------------

TEST(MpegEncoder, GopStructuresDecodeExactly) {
  struct Case {
    VideoStandard standard;
    int n, m;
    bool closed;
    int frames;
  };
  const Case cases[] = {
      {VideoStandard::mpeg2, 1, 1, false, 6},   {VideoStandard::mpeg2, 12, 1, false, 15},
      {VideoStandard::mpeg2, 12, 3, false, 26}, {VideoStandard::mpeg2, 12, 3, true, 26},
      {VideoStandard::mpeg2, 9, 2, false, 20},  {VideoStandard::mpeg1, 1, 1, false, 6},
      {VideoStandard::mpeg1, 12, 1, false, 26}, {VideoStandard::mpeg1, 12, 1, true, 14},
  };
  for (const Case& c : cases) {
    EncoderSettings settings = base_settings();
    settings.standard = c.standard;
    settings.gop_size = c.n;
    settings.anchor_distance = c.m;
    settings.closed_gop = c.closed;
    SCOPED_TRACE(describe(settings));
    const Encoded encoded = encode(settings, c.frames);
    expect_conformant(settings, encoded, c.frames);
    // Coded order: each B follows the anchor after it; pictures types follow N and M.
    int b_pictures = 0;
    for (const CodedPicture& picture : encoded.pictures) {
      EXPECT_LE(picture.dts, picture.pts);
      if (picture.picture_type == 'B') ++b_pictures;
      if (picture.display_index % c.n == 0) {
        EXPECT_EQ(picture.picture_type, 'I');
      }
    }
    EXPECT_EQ(b_pictures > 0, c.m > 1);
    if (c.n > 1) {
      EXPECT_GT(encoded.statistics.forward_macroblocks, 0);
    }
    if (c.m > 1) {
      EXPECT_GT(encoded.statistics.backward_macroblocks + encoded.statistics.bidirectional_macroblocks, 0);
    }
  }
}

// libavcodec's default (SIMD) IDCT is not the reference one our reconstruction copies; it
// must still stay far inside the 50 dB bound, with no drift across a GOP.
TEST(MpegEncoder, DefaultDecoderIdctStaysWithinFiftyDecibels) {
  EncoderSettings settings = base_settings(256, 192);
  settings.qscale = 4;
  const Encoded encoded = encode(settings, 13);
  const auto decoded = decode(without_end_code(encoded.stream), settings.standard, true, FF_IDCT_AUTO);
  EXPECT_EQ(g_decoder_errors, 0) << g_last_decoder_error;
  ASSERT_EQ(decoded.size(), 13u);
  int exact = 0;
  double worst = 99;
  for (int i = 0; i < 13; ++i) {
    const auto& reconstruction = *encoded.reconstructions.at(i);
    worst = std::min({worst, plane_psnr(decoded[i].y, reconstruction.y), plane_psnr(decoded[i].cb, reconstruction.cb),
                      plane_psnr(decoded[i].cr, reconstruction.cr)});
    exact += decoded[i].y == reconstruction.y && decoded[i].cb == reconstruction.cb;
  }
  std::printf("default libavcodec IDCT: %d of 13 frames bit-exact, worst plane PSNR %.1f dB\n", exact, worst);
  EXPECT_GE(worst, 50.0);
}

TEST(MpegEncoder, FrameSizesIncludingPaddedHeightsDecodeExactly) {
  for (auto [width, height, frames] : {std::tuple{512, 512, 8}, std::tuple{640, 360, 8}, std::tuple{1280, 720, 5}}) {
    EncoderSettings settings = base_settings(width, height);
    settings.gop_size = 6;
    settings.anchor_distance = 3;
    SCOPED_TRACE(describe(settings));
    const Encoded encoded = encode(settings, frames);
    expect_conformant(settings, encoded, frames);
  }
}

// Every quantiser_scale_code with both scale types (a sample by default; all with
// R2M_FULL_CONFORMANCE=1), also through intra VLC format, DC precision and custom matrices.
TEST(MpegEncoder, QuantiserScaleCodesAndCodingOptionsDecodeExactly) {
  const bool full = std::getenv("R2M_FULL_CONFORMANCE") != nullptr;
  const std::vector<int> codes = full ? [] {
    std::vector<int> all;
    for (int code = 1; code <= 31; ++code) all.push_back(code);
    return all;
  }() : std::vector<int>{1, 2, 5, 12, 23, 31};
  for (bool nonlinear : {false, true})
    for (int code : codes) {
      EncoderSettings settings = base_settings(64, 48);
      settings.nonlinear_qscale = nonlinear;
      settings.qscale = quantiser_scale_from_code(code, nonlinear);
      settings.gop_size = 6;
      settings.anchor_distance = 3;
      settings.intra_vlc_format = code % 2 == 0;
      settings.intra_dc_precision_bits = 8 + code % 3;
      SCOPED_TRACE(describe(settings) + " dc bits " + std::to_string(settings.intra_dc_precision_bits));
      const Encoded encoded = encode(settings, 7);
      expect_conformant(settings, encoded, 7);
      for (const CodedPicture& picture : encoded.pictures) EXPECT_EQ(picture.quantiser_scale, settings.qscale);
    }
  for (int code : codes) {
    EncoderSettings settings = base_settings(64, 48);
    settings.standard = VideoStandard::mpeg1;
    settings.qscale = 2 * code;
    settings.anchor_distance = 1;
    settings.gop_size = 4;
    SCOPED_TRACE(describe(settings));
    const Encoded encoded = encode(settings, 6);
    expect_conformant(settings, encoded, 6);
  }
  EncoderSettings custom = base_settings(64, 48);
  QuantiserMatrix intra = kDefaultIntraMatrix, inter{};
  for (int i = 0; i < 64; ++i) inter[i] = static_cast<std::uint8_t>(16 + (i % 8) + (i / 8));
  intra[63] = 99;
  custom.intra_matrix = intra;
  custom.non_intra_matrix = inter;
  for (VideoStandard standard : {VideoStandard::mpeg2, VideoStandard::mpeg1}) {
    custom.standard = standard;
    custom.anchor_distance = standard == VideoStandard::mpeg2 ? 3 : 1;
    SCOPED_TRACE("custom matrices " + describe(custom));
    expect_conformant(custom, encode(custom, 7), 7);
  }
}

TEST(MpegEncoder, PerMacroblockQuantiserMapIsHonoured) {
  EncoderSettings settings = base_settings(128, 96);
  settings.gop_size = 6;
  testing::SyntheticSequence sequence;
  sequence.width = settings.width;
  sequence.height = settings.height;
  MpegEncoder encoder(settings);
  auto map = std::make_shared<QuantiserMap>();
  map->macroblocks_x = 8;
  map->macroblocks_y = 6;
  for (int i = 0; i < 48; ++i) map->quantiser_scale.push_back(i % 2 ? 4.f : 40.f);
  std::vector<std::uint8_t> stream;
  std::map<int, std::shared_ptr<const image::YuvFrame>> reconstructions;
  for (int frame = 0; frame < 7; ++frame) {
    PushResult result = encoder.push(frame, sequence.render(frame), sequence.motion(frame), map);
    if (frame == 6) result = encoder.flush();
    for (std::size_t i = 0; i < result.pictures.size(); ++i) {
      stream.insert(stream.end(), result.pictures[i].bytes.begin(), result.pictures[i].bytes.end());
      reconstructions[result.pictures[i].display_index] = result.reconstructions[i];
      EXPECT_EQ(result.pictures[i].picture_type == 'I' ? result.pictures[i].quantiser_scale : 22,
                22);  // mean of 4 and 40 over intra macroblocks
    }
    stream.insert(stream.end(), result.end_of_sequence.begin(), result.end_of_sequence.end());
  }
  const auto decoded = decode(without_end_code(stream), settings.standard);
  EXPECT_EQ(g_decoder_errors, 0) << g_last_decoder_error;
  ASSERT_EQ(decoded.size(), reconstructions.size());
  for (std::size_t i = 0; i < decoded.size(); ++i) EXPECT_EQ(decoded[i].y, reconstructions.at(static_cast<int>(i))->y);
}

TEST(MpegEncoder, RendererMotionBeatsZeroMotionAndUsesInterMacroblocks) {
  EncoderSettings settings = base_settings(256, 192);
  settings.gop_size = 12;
  settings.anchor_distance = 3;
  const Encoded exact = encode(settings, 13, true);
  const Encoded zero = encode(settings, 13, false);
  expect_conformant(settings, exact, 13);
  const auto& s = exact.statistics;
  const std::int64_t inter = s.forward_macroblocks + s.backward_macroblocks + s.bidirectional_macroblocks;
  EXPECT_GT(inter, 4 * s.intra_macroblocks / 13) << "intra " << s.intra_macroblocks << " inter " << inter;
  EXPECT_LT(exact.stream.size() * 100, zero.stream.size() * 90)
      << "exact " << exact.stream.size() << " bytes, zero vectors " << zero.stream.size() << " bytes";
  double psnr_exact = 0, psnr_zero = 0;
  for (const auto& picture : exact.pictures) psnr_exact += picture.psnr_y;
  for (const auto& picture : zero.pictures) psnr_zero += picture.psnr_y;
  std::printf("renderer vectors: %zu bytes, mean PSNR %.2f dB; zero vectors: %zu bytes, %.2f dB; intra %lld forward %lld "
              "backward %lld bidirectional %lld skipped %lld\n",
              exact.stream.size(), psnr_exact / exact.pictures.size(), zero.stream.size(), psnr_zero / zero.pictures.size(),
              static_cast<long long>(s.intra_macroblocks), static_cast<long long>(s.forward_macroblocks),
              static_cast<long long>(s.backward_macroblocks), static_cast<long long>(s.bidirectional_macroblocks),
              static_cast<long long>(s.skipped_macroblocks));
  EXPECT_GT(psnr_exact, psnr_zero - 0.5 * exact.pictures.size());
}

// The renderer computes motion only where the encoder reads it: the encoder asks for sampled
// rows, never for a whole field, once per picture and reference picture.
class RowRequests : public camera::MotionSource {
 public:
  explicit RowRequests(std::shared_ptr<const camera::MotionSource> inner) : inner_(std::move(inner)) {}
  int frame() const override { return inner_->frame(); }
  const std::vector<float>& view_depth() const override { return inner_->view_depth(); }
  camera::MotionField toward(int reference_frame, const camera::MotionSource* reference) const override {
    ADD_FAILURE() << "the encoder asked frame " << frame() << " for its whole field toward " << reference_frame;
    return inner_->toward(reference_frame, reference);
  }
  void toward_rows(int reference_frame, int row_step, const camera::MotionSource* reference,
                   camera::SampledMotionField& field) const override {
    ++requests;
    EXPECT_EQ(row_step, 8);
    inner_->toward_rows(reference_frame, row_step, reference, field);
  }
  mutable int requests = 0;

 private:
  std::shared_ptr<const camera::MotionSource> inner_;
};

TEST(MpegEncoder, MotionRowsAreRequestedOncePerPictureAndReference) {
  EncoderSettings settings = base_settings(64, 48);
  settings.gop_size = 12;
  settings.anchor_distance = 3;
  testing::SyntheticSequence sequence;
  sequence.width = 64;
  sequence.height = 48;
  MpegEncoder encoder(settings);
  std::vector<std::shared_ptr<RowRequests>> sources;
  for (int frame = 0; frame < 7; ++frame) {
    sources.push_back(std::make_shared<RowRequests>(sequence.motion(frame)));
    encoder.push(frame, sequence.render(frame), sources.back());
  }
  encoder.flush();
  EXPECT_EQ(sources[0]->requests, 0);  // I
  EXPECT_EQ(sources[3]->requests, 1);  // P: previous anchor
  EXPECT_EQ(sources[1]->requests, 2);  // B: both anchors
  EXPECT_EQ(sources[6]->requests, 1);
}

TEST(MpegEncoder, NoDriftOverThreeHundredPredictedFrames) {
  EncoderSettings settings = base_settings(48, 32);
  settings.gop_size = 300;
  settings.anchor_distance = 1;
  settings.qscale = 4;
  for (VideoStandard standard : {VideoStandard::mpeg2, VideoStandard::mpeg1}) {
    settings.standard = standard;
    SCOPED_TRACE(describe(settings));
    const Encoded encoded = encode(settings, 300);
    expect_conformant(settings, encoded, 300);
  }
}

TEST(MpegEncoder, ConstantBitrateKeepsTheVbvAndTheRate) {
  double previous_psnr = 0;
  for (std::int64_t bit_rate : {400000, 1000000, 3000000}) {
    EncoderSettings settings = base_settings(256, 192);
    settings.rate_control = RateControlMode::constant_bitrate;
    settings.bit_rate = bit_rate;
    settings.vbv_buffer_bits = bit_rate / 2;
    settings.gop_size = 12;
    settings.anchor_distance = 3;
    SCOPED_TRACE("CBR " + std::to_string(bit_rate));
    const int frames = 48;
    const Encoded encoded = encode(settings, frames);
    expect_conformant(settings, encoded, frames);
    const auto& s = encoded.statistics;
    ASSERT_EQ(s.vbv_fullness_before_removal.size(), encoded.pictures.size());
    const double frame_bits = bit_rate / 30.0;
    for (std::size_t i = 0; i < encoded.pictures.size(); ++i) {
      const double bits = encoded.pictures[i].bytes.size() * 8.0;
      EXPECT_LE(bits, s.vbv_fullness_before_removal[i]) << "underflow at coded picture " << i;
      EXPECT_LE(s.vbv_fullness_before_removal[i], settings.vbv_buffer_bits + 1.0) << "overflow at " << i;
      if (i + 1 < encoded.pictures.size()) {
        EXPECT_LE(s.vbv_fullness_before_removal[i] - bits + frame_bits, settings.vbv_buffer_bits + 8.0) << i;
      }
    }
    // What the channel delivered minus what the decoder removed is what the buffer holds, so
    // the bits spent cannot drift from the rate by more than one buffer.
    double total = 0, psnr = 0;
    for (const auto& picture : encoded.pictures) {
      total += picture.bytes.size() * 8.0;
      psnr += picture.psnr_y / frames;
    }
    EXPECT_LE(std::abs(total - frame_bits * frames), static_cast<double>(settings.vbv_buffer_bits));
    EXPECT_GT(psnr, previous_psnr) << "a higher bit rate must buy quality";
    previous_psnr = psnr;
  }
}

TEST(MpegEncoder, BitrateScheduleIsFollowed) {
  EncoderSettings settings = base_settings(256, 192);
  settings.rate_control = RateControlMode::constant_bitrate;
  settings.bit_rate = 1000000;
  settings.vbv_buffer_bits = 500000;
  settings.anchor_distance = 1;
  for (int frame = 0; frame < 60; ++frame) settings.bitrate_schedule.push_back(frame < 30 ? 1000000 : 300000);
  const Encoded encoded = encode(settings, 60);
  expect_conformant(settings, encoded, 60);
  double first = 0, second = 0;
  for (const auto& picture : encoded.pictures) (picture.display_index < 30 ? first : second) += picture.bytes.size() * 8.0;
  EXPECT_GT(first, 2.0 * second);
  int first_q = 0, last_q = 0;
  for (const auto& picture : encoded.pictures) {
    if (picture.display_index == 24) first_q = picture.quantiser_scale;
    if (picture.display_index == 59) last_q = picture.quantiser_scale;
  }
  EXPECT_GT(last_q, first_q);
}

// A bit rate below what even DC-only I-pictures and residual-free P-pictures cost: the
// encoder repeats pictures (an I-picture's slot included, the I-picture then coming with a
// later frame) instead of failing, the VBV holds, and every picture still decodes as the
// encoder reconstructed it.
TEST(MpegEncoder, StarvedConstantBitrateRepeatsPicturesAndNeverFails) {
  for (VideoStandard standard : {VideoStandard::mpeg1, VideoStandard::mpeg2}) {
    EncoderSettings settings = base_settings(256, 192);
    settings.standard = standard;
    settings.rate_control = RateControlMode::constant_bitrate;
    settings.gop_size = 15;
    settings.anchor_distance = 1;
    settings.closed_gop = true;
    // 1 Mbit/s for the first GOP fills the pictures' complexities; then 60 kbit/s, 2,000 bits a
    // frame, while a 192-macroblock picture with a vector per macroblock costs more.
    settings.bit_rate = 1000000;
    settings.vbv_buffer_bits = 40000;
    for (int frame = 0; frame < 75; ++frame) settings.bitrate_schedule.push_back(frame < 15 ? 1000000 : 60000);
    SCOPED_TRACE(describe(settings));
    const int frames = 75;
    Encoded encoded;
    ASSERT_NO_THROW(encoded = encode(settings, frames));
    expect_conformant(settings, encoded, frames);
    const auto& s = encoded.statistics;
    EXPECT_GT(s.repeated_pictures, 0);
    EXPECT_EQ(s.vbv_underflows, 0);
    for (std::size_t i = 0; i < encoded.pictures.size(); ++i)
      EXPECT_LE(encoded.pictures[i].bytes.size() * 8.0, s.vbv_fullness_before_removal[i]) << "underflow at " << i;
    int repeated = 0, postponed_intra = 0, intra = 0;
    for (const CodedPicture& picture : encoded.pictures) {
      repeated += picture.repeated;
      intra += picture.picture_type == 'I';
      // A repeat in an I-picture's slot of the original GOP pattern.
      postponed_intra += picture.repeated && picture.display_index % settings.gop_size == 0;
    }
    EXPECT_EQ(repeated, s.repeated_pictures);
    EXPECT_GT(postponed_intra, 0) << "no I-picture had to wait";
    EXPECT_GE(intra, 2) << "the postponed I-pictures came later";
  }
}

// Under a live target that drops tenfold the qscale walks to its new level a step at a time.
TEST(MpegEncoder, QscaleStepLimitsHowFastTheQuantiserMoves) {
  EncoderSettings settings = base_settings(256, 192);
  settings.standard = VideoStandard::mpeg1;
  settings.rate_control = RateControlMode::constant_bitrate;
  settings.gop_size = 15;
  settings.anchor_distance = 1;
  settings.bit_rate = 2000000;
  settings.vbv_buffer_bits = 1000000;
  settings.max_qscale_step = 2;
  for (int frame = 0; frame < 90; ++frame) settings.bitrate_schedule.push_back(frame < 30 ? 2000000 : 200000);
  const Encoded encoded = encode(settings, 90);
  expect_conformant(settings, encoded, 90);
  EXPECT_EQ(encoded.statistics.reencoded_pictures, 0);
  int largest_step = 0;
  for (std::size_t i = 1; i < encoded.pictures.size(); ++i)
    largest_step = std::max(largest_step, std::abs(encoded.pictures[i].quantiser_scale - encoded.pictures[i - 1].quantiser_scale));
  EXPECT_LE(largest_step, 4) << "quantiser_scale 2 per code, 2 codes a picture";
  double last_gop = 0;
  for (std::size_t i = encoded.pictures.size() - 15; i < encoded.pictures.size(); ++i) last_gop += encoded.pictures[i].quantiser_scale / 15.0;
  EXPECT_GE(last_gop, 3.0 * encoded.pictures[29].quantiser_scale) << "the qscale did follow";
}

TEST(MpegEncoder, LumaDctIsPublishedAtPushWithTheQuantisedVersion) {
  EncoderSettings settings = base_settings(64, 48);
  settings.qscale = 16;
  const Encoded encoded = encode(settings, 3);
  for (int frame = 0; frame < 3; ++frame) {
    const LumaDct& dct = *encoded.luma_dct[frame];
    EXPECT_EQ(dct.blocks_x(), 8);
    EXPECT_EQ(dct.blocks_y(), 6);
    EXPECT_EQ(dct.quantiser_scale, 16);
    ASSERT_EQ(dct.original.size(), 48u * 64u);
    double mean = 0;
    testing::SyntheticSequence sequence;
    sequence.width = 64;
    sequence.height = 48;
    const auto source = sequence.render(frame);
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) mean += source->y[y * 64 + x] / 64.0;
    EXPECT_NEAR(dct.original[0], 8 * mean, 0.01);
    for (std::size_t i = 0; i < dct.original.size(); ++i) {
      const float step = dct.intra_matrix[i % 64] * 16 / 16.f;
      EXPECT_LE(std::abs(dct.original[i] - dct.dequantized[i]), i % 64 == 0 ? 4.f : step + 1.f);
    }
  }
}

TEST(MpegEncoder, SameBitsOnOneThreadAsOnMany) {
  EncoderSettings settings = base_settings(128, 96);
  const Encoded parallel = encode(settings, 8);
  Encoded serial;
  {
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    serial = encode(settings, 8);
  }
  EXPECT_EQ(parallel.stream, serial.stream);
}

TEST(MpegEncoder, NotPublishingTheLumaDctChangesNoBit) {
  EncoderSettings settings = base_settings(64, 48);
  const Encoded published = encode(settings, 8);
  settings.publish_luma_dct = false;
  testing::SyntheticSequence sequence;
  sequence.width = 64;
  sequence.height = 48;
  MpegEncoder encoder(settings);
  std::vector<std::uint8_t> stream;
  for (int frame = 0; frame < 8; ++frame) {
    const PushResult result = encoder.push(frame, sequence.render(frame), sequence.motion(frame));
    EXPECT_EQ(result.luma_dct, nullptr);
    for (const auto& picture : result.pictures) stream.insert(stream.end(), picture.bytes.begin(), picture.bytes.end());
  }
  for (const auto& picture : encoder.flush().pictures) stream.insert(stream.end(), picture.bytes.begin(), picture.bytes.end());
  EXPECT_EQ(stream, published.stream);
}

TEST(MpegEncoder, ValidationRejectsMalformedSettingsWithClearMessages) {
  auto errors_of = [](auto change) {
    EncoderSettings settings = base_settings();
    change(settings);
    std::string all;
    for (const auto& error : settings.validate()) all += error + "\n";
    return all;
  };
  EXPECT_EQ(errors_of([](EncoderSettings&) {}), "");
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.qscale = 0; }).find("qscale 0"), std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.qscale = 7; }).find("linear quantiser_scale"), std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.nonlinear_qscale = true; s.qscale = 9; }).find("non-linear"), std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.gop_size = 2; s.anchor_distance = 3; }).find("exceeds the GOP size"),
            std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.width = 101; }).find("even"), std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) {
              s.rate_control = RateControlMode::constant_bitrate;
              s.bit_rate = 100000000;
            }).find("level"),
            std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.standard = VideoStandard::mpeg1; }).find("MPEG-1"), std::string::npos);
  // MPEG-1's header: 0x3FFFF in bit_rate means "variable", and vbv_buffer_size has 10 bits.
  auto mpeg1_cbr = [](EncoderSettings& s) {
    s.standard = VideoStandard::mpeg1;
    s.anchor_distance = 1;
    s.rate_control = RateControlMode::constant_bitrate;
  };
  EXPECT_EQ(errors_of([&](EncoderSettings& s) {
              mpeg1_cbr(s);
              s.bit_rate = 0x3FFFE * 400;
            }),
            "");
  EXPECT_NE(errors_of([&](EncoderSettings& s) {
              mpeg1_cbr(s);
              s.bit_rate = 0x3FFFE * 400 + 1;
            }).find("MPEG-1 sequence header"),
            std::string::npos);
  EXPECT_NE(errors_of([&](EncoderSettings& s) {
              mpeg1_cbr(s);
              s.bit_rate = 4000000;
              s.vbv_buffer_bits = 1024 * 16384;
            }).find("VBV buffer exceeds"),
            std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.fps_numerator = 29; }).find("frame rate"), std::string::npos);
  EXPECT_NE(errors_of([](EncoderSettings& s) { s.intra_dc_precision_bits = 11; }).find("DC precision"), std::string::npos);
  EXPECT_THROW(MpegEncoder([] {
                 EncoderSettings s = base_settings();
                 s.qscale = 0;
                 return s;
               }()),
               std::invalid_argument);
  EXPECT_EQ(MpegEncoder(base_settings(1280, 720)).level_name(), "high-1440");
  EXPECT_EQ(MpegEncoder(base_settings(640, 360)).level_name(), "main");
}

}  // namespace
}  // namespace r2m::codec

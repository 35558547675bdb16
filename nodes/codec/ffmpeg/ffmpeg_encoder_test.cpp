#include "nodes/codec/ffmpeg/ffmpeg_encoder.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <numeric>
#include <optional>

#include "nodes/sink/test_pattern.h"
#include "nodes/sink/video_decoder.h"

namespace r2m::codec {
namespace {

// What the start codes of one access unit say, read straight from the bytes so that the test
// checks the stream, not the encoder's own account of it.
struct ParsedAccessUnit {
  int picture_count = 0;
  char picture_type = '?';
  std::vector<int> slice_quantiser_scale_codes;
  std::optional<bool> closed_gop;  // set when a GOP header precedes the picture
  std::optional<int> q_scale_type;  // MPEG-2 picture coding extension: 0 linear, 1 non-linear
};

ParsedAccessUnit parse_access_unit(const std::vector<std::uint8_t>& bytes) {
  ParsedAccessUnit parsed;
  for (std::size_t i = 0; i + 5 < bytes.size(); ++i) {
    if (bytes[i] != 0 || bytes[i + 1] != 0 || bytes[i + 2] != 1) continue;
    const std::uint8_t code = bytes[i + 3];
    if (code == 0x00) {
      // picture_header: temporal_reference (10 bits), picture_coding_type (3 bits).
      const int coding_type = (bytes[i + 5] >> 3) & 0x7;
      parsed.picture_type = coding_type == 1 ? 'I' : coding_type == 2 ? 'P' : coding_type == 3 ? 'B' : '?';
      ++parsed.picture_count;
    } else if (code >= 0x01 && code <= 0xAF) {
      // slice(): quantiser_scale_code is the first 5 bits after the start code (no
      // slice_vertical_position_extension below 2800 lines).
      parsed.slice_quantiser_scale_codes.push_back(bytes[i + 4] >> 3);
    } else if (code == 0xB5 && (bytes[i + 4] >> 4) == 8 && i + 7 < bytes.size()) {
      // picture_coding_extension: id (4), f_codes (16), intra_dc_precision (2),
      // picture_structure (2), three flags, then q_scale_type: bit 27 after the start code.
      parsed.q_scale_type = (bytes[i + 7] >> 4) & 1;
    } else if (code == 0xB8 && i + 7 < bytes.size()) {
      // group_of_pictures_header: time_code (25 bits), then closed_gop.
      parsed.closed_gop = ((bytes[i + 7] >> 6) & 1) != 0;
    }
    i += 3;
  }
  return parsed;
}

FfmpegEncoderSettings settings_for(int n, int m, int qscale = 8) {
  FfmpegEncoderSettings settings;
  settings.width = 128;
  settings.height = 128;
  settings.gop_n = n;
  settings.gop_m = m;
  settings.qscale = qscale;
  return settings;
}

std::vector<CodedPicture> encode_test_sequence(const FfmpegEncoderSettings& settings, int frames) {
  FfmpegEncoder encoder(settings);
  std::vector<CodedPicture> pictures;
  for (int i = 0; i < frames; ++i) {
    CodedPictures ready = encoder.push(i, sink::moving_test_frame(settings.width, settings.height, i));
    for (CodedPicture& picture : ready.pictures) pictures.push_back(std::move(picture));
  }
  for (CodedPicture& picture : encoder.flush().pictures) pictures.push_back(std::move(picture));
  return pictures;
}

std::filesystem::path write_elementary_stream(const std::vector<CodedPicture>& pictures, const std::string& name) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("r2m_ffmpeg_encoder_" + std::to_string(getpid()) + "_" + name);
  std::ofstream file(path, std::ios::binary);
  for (const CodedPicture& picture : pictures)
    file.write(reinterpret_cast<const char*>(picture.bytes.data()), static_cast<std::streamsize>(picture.bytes.size()));
  return path;
}

std::size_t total_bytes(const std::vector<CodedPicture>& pictures) {
  return std::accumulate(pictures.begin(), pictures.end(), std::size_t{0},
                         [](std::size_t sum, const CodedPicture& picture) { return sum + picture.bytes.size(); });
}

// True when some problem names `setting` and says `words`.
bool mentions(const std::vector<SettingProblem>& errors, const std::string& setting, const std::string& words) {
  for (const SettingProblem& error : errors)
    if (error.setting == setting && error.message.find(words) != std::string::npos) return true;
  return false;
}

TEST(FfmpegEncoderValidation, AcceptsTheDefaultsAtAValidSize) {
  EXPECT_TRUE(validate(settings_for(12, 3, 16)).empty());
}

TEST(FfmpegEncoderValidation, RejectsMalformedSettingsWithReadableMessages) {
  auto errors_for = [](auto change) {
    FfmpegEncoderSettings settings = settings_for(12, 3, 16);
    change(settings);
    return validate(settings);
  };
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.qscale = 0; }), "qscale", "qscale"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.qscale = 7; }), "qscale", "even number from 2 to 62"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.qscale = 64; }), "qscale", "qscale"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.standard = VideoStandard::mpeg1; s.qscale = 32; }), "qscale", "1 to 31"));
  EXPECT_TRUE(errors_for([](auto& s) { s.standard = VideoStandard::mpeg1; s.qscale = 7; }).empty());
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.gop_m = 13; }), "gop.m", "must not exceed gop n"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.gop_n = 0; }), "gop.n", "gop n"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.width = 130; }), "size", "multiples of 16"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.fps_numerator = 29; }), "fps", "frame rate of 29/1"));
  EXPECT_TRUE(errors_for([](auto& s) { s.fps_numerator = 30000; s.fps_denominator = 1001; }).empty());
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.bit_rate = 20'000'000; }), "bitrate", "main level limit"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.threads = 0; }), "threads", "threads"));
  EXPECT_TRUE(mentions(errors_for([](auto& s) { s.bit_rate = 1'000'000; s.vbv_buffer_bits = 900'000; }), "vbv_buffer",
                       "0.728 s"));
  EXPECT_THROW(FfmpegEncoder(settings_for(2, 3)), std::invalid_argument);
}

// ISO 13818-2 linear scale: quantiser_scale = 2 * quantiser_scale_code, which is FFmpeg's qscale.
TEST(FfmpegEncoderQuantiser, Mpeg2SlicesCarryHalfTheQscale) {
  for (int qscale : {2, 8, 16, 48, 62}) {
    SCOPED_TRACE(qscale);
    const std::vector<CodedPicture> pictures = encode_test_sequence(settings_for(12, 3, qscale), 13);
    ASSERT_EQ(pictures.size(), 13u);
    for (const CodedPicture& picture : pictures) {
      const ParsedAccessUnit parsed = parse_access_unit(picture.bytes);
      EXPECT_EQ(picture.quantiser_scale, qscale);
      EXPECT_EQ(parsed.q_scale_type, 0);  // the linear table, where quantiser_scale = 2 * code
      ASSERT_EQ(parsed.slice_quantiser_scale_codes.size(), 128u / 16u);  // one slice per macroblock row
      for (int code : parsed.slice_quantiser_scale_codes) EXPECT_EQ(code, qscale / 2) << picture.picture_type;
    }
  }
}

TEST(FfmpegEncoderQuantiser, Mpeg1SlicesCarryTheQscaleItself) {
  for (int qscale : {1, 5, 31}) {
    SCOPED_TRACE(qscale);
    FfmpegEncoderSettings settings = settings_for(12, 1, qscale);
    settings.standard = VideoStandard::mpeg1;
    for (const CodedPicture& picture : encode_test_sequence(settings, 6)) {
      EXPECT_EQ(picture.quantiser_scale, qscale);
      for (int code : parse_access_unit(picture.bytes).slice_quantiser_scale_codes) EXPECT_EQ(code, qscale);
    }
  }
}

TEST(FfmpegEncoderGop, IbbpHasTheRequestedStructureInCodedOrder) {
  const std::vector<CodedPicture> pictures = encode_test_sequence(settings_for(12, 3), 30);
  ASSERT_EQ(pictures.size(), 30u);
  std::vector<int> displayed;
  for (const CodedPicture& picture : pictures) {
    const ParsedAccessUnit parsed = parse_access_unit(picture.bytes);
    EXPECT_EQ(parsed.picture_count, 1);
    EXPECT_EQ(parsed.picture_type, picture.picture_type);
    EXPECT_EQ(picture.pts, picture.display_index);  // the first frame pushed was 0
    EXPECT_LE(picture.dts, picture.pts);
    const int i = picture.display_index;
    // The last frames have no later anchor, so the encoder closes the sequence with a P-picture.
    const char expected = i % 12 == 0 ? 'I' : (i % 3 == 0 || i == 29) ? 'P' : 'B';
    EXPECT_EQ(picture.picture_type, expected) << "display " << i;
    if (picture.picture_type == 'I') {
      EXPECT_TRUE(parsed.closed_gop.has_value());
    }
    displayed.push_back(i);
  }
  // Decode order is strictly increasing dts; every frame appears once.
  for (std::size_t k = 1; k < pictures.size(); ++k) EXPECT_EQ(pictures[k].dts, pictures[k - 1].dts + 1);
  std::sort(displayed.begin(), displayed.end());
  for (int i = 0; i < 30; ++i) EXPECT_EQ(displayed[i], i);
}

TEST(FfmpegEncoderGop, ClosedGopsSetTheFlagAndReferenceNothingBefore) {
  FfmpegEncoderSettings settings = settings_for(12, 3);
  settings.closed_gop = true;
  const std::vector<CodedPicture> pictures = encode_test_sequence(settings, 30);
  int last_i_display = -1;
  for (const CodedPicture& picture : pictures) {
    const ParsedAccessUnit parsed = parse_access_unit(picture.bytes);
    if (picture.picture_type == 'I') {
      ASSERT_TRUE(parsed.closed_gop.has_value());
      EXPECT_TRUE(*parsed.closed_gop);
      last_i_display = picture.display_index;
    }
    // A B-picture shown before its GOP's I-picture would predict from the previous GOP.
    EXPECT_GE(picture.display_index, last_i_display);
  }
}

TEST(FfmpegEncoderGop, OpenGopsLeaveTheFlagClear) {
  const std::vector<CodedPicture> pictures = encode_test_sequence(settings_for(12, 3), 30);
  int open_gops = 0;
  for (const CodedPicture& picture : pictures) {
    const ParsedAccessUnit parsed = parse_access_unit(picture.bytes);
    if (picture.picture_type == 'I' && picture.display_index > 0 && !parsed.closed_gop.value_or(true)) ++open_gops;
  }
  EXPECT_EQ(open_gops, 2);  // the GOPs starting at frames 12 and 24
}

TEST(FfmpegEncoder, SameInputGivesTheSameBytes) {
  const std::vector<CodedPicture> first = encode_test_sequence(settings_for(12, 3), 20);
  const std::vector<CodedPicture> second = encode_test_sequence(settings_for(12, 3), 20);
  ASSERT_EQ(first.size(), second.size());
  for (std::size_t k = 0; k < first.size(); ++k) EXPECT_EQ(first[k].bytes, second[k].bytes) << k;
}

// The reported PSNR is the encoder's reconstruction against the source; a standard decoder
// reproduces that reconstruction, so the decoded frames must show the same figure.
TEST(FfmpegEncoder, DecodesInDisplayOrderWithTheReportedPsnr) {
  for (int m : {1, 3}) {
    SCOPED_TRACE(m);
    const std::vector<CodedPicture> pictures = encode_test_sequence(settings_for(12, m, 6), 30);
    const std::filesystem::path path = write_elementary_stream(pictures, "order.m2v");
    const std::vector<image::YuvFrame> decoded = sink::decode_video_file(path.string());
    std::filesystem::remove(path);
    ASSERT_EQ(decoded.size(), 30u);
    std::vector<double> reported(30);
    for (const CodedPicture& picture : pictures) reported[picture.display_index] = picture.psnr_y;
    for (int i = 0; i < 30; ++i) {
      EXPECT_EQ(sink::read_test_frame_number(decoded[i]), i);
      const double psnr = sink::luma_psnr(sink::moving_test_frame(128, 128, i), decoded[i]);
      EXPECT_GT(psnr, 35.0) << "frame " << i;
      EXPECT_NEAR(psnr, reported[i], 0.05) << "frame " << i;
    }
  }
}

TEST(FfmpegEncoder, MotionSearchBeatsZeroMotionOnPanningContent) {
  FfmpegEncoderSettings searched = settings_for(30, 1, 8);
  FfmpegEncoderSettings zero = searched;
  zero.motion_estimation = MotionEstimation::zero;
  const std::size_t searched_bytes = total_bytes(encode_test_sequence(searched, 20));
  const std::size_t zero_bytes = total_bytes(encode_test_sequence(zero, 20));
  EXPECT_LT(static_cast<double>(searched_bytes), 0.8 * static_cast<double>(zero_bytes));
}

TEST(FfmpegEncoder, ConstantBitrateMeetsTheTargetAndReportsItsQuantiser) {
  FfmpegEncoderSettings settings = settings_for(12, 3);
  settings.bit_rate = 400'000;
  const int frames = 60;
  const std::vector<CodedPicture> pictures = encode_test_sequence(settings, frames);
  const double bits_per_second = 8.0 * static_cast<double>(total_bytes(pictures)) * 30.0 / frames;
  EXPECT_NEAR(bits_per_second, 400'000.0, 0.15 * 400'000.0);
  bool quantiser_varied = false;
  for (const CodedPicture& picture : pictures) {
    const ParsedAccessUnit parsed = parse_access_unit(picture.bytes);
    ASSERT_FALSE(parsed.slice_quantiser_scale_codes.empty());
    EXPECT_EQ(picture.quantiser_scale, 2 * parsed.slice_quantiser_scale_codes.front());
    quantiser_varied |= picture.quantiser_scale != pictures.front().quantiser_scale;
  }
  EXPECT_TRUE(quantiser_varied);
}

TEST(FfmpegEncoder, TimestampsStartAtTheFirstFramePushed) {
  FfmpegEncoder encoder(settings_for(12, 3));
  std::vector<CodedPicture> pictures;
  for (int i = 40; i < 47; ++i)
    for (CodedPicture& picture : encoder.push(i, sink::moving_test_frame(128, 128, i)).pictures) pictures.push_back(picture);
  for (CodedPicture& picture : encoder.flush().pictures) pictures.push_back(picture);
  ASSERT_EQ(pictures.size(), 7u);
  EXPECT_EQ(pictures.front().display_index, 40);
  EXPECT_EQ(pictures.front().pts, 0);
  for (const CodedPicture& picture : pictures) EXPECT_EQ(picture.pts, picture.display_index - 40);
}

TEST(FfmpegEncoder, RejectsFramesOfTheWrongSizeOrOrder) {
  FfmpegEncoder encoder(settings_for(12, 3));
  EXPECT_THROW(encoder.push(0, sink::moving_test_frame(256, 128, 0)), std::invalid_argument);
  encoder.push(3, sink::moving_test_frame(128, 128, 0));
  EXPECT_THROW(encoder.push(3, sink::moving_test_frame(128, 128, 1)), std::invalid_argument);
}

}  // namespace
}  // namespace r2m::codec

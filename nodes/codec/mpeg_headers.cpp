#include "nodes/codec/mpeg_headers.h"

#include <cmath>

#include "nodes/codec/encoder_settings.h"

namespace r2m::codec::encoder {
namespace {

constexpr std::uint8_t kPictureStartCode = 0x00;
constexpr std::uint8_t kSequenceHeaderCode = 0xB3;
constexpr std::uint8_t kExtensionStartCode = 0xB5;
constexpr std::uint8_t kSequenceEndCode = 0xB7;
constexpr std::uint8_t kGroupStartCode = 0xB8;

}  // namespace

void write_sequence_header(BitWriter& out, const SequenceHeaderFields& fields) {
  const EncoderSettings& settings = *fields.settings;
  const MpegLevel* level = fields.level;
  const bool mpeg1 = settings.standard == VideoStandard::mpeg1;
  const bool vbr = !fields.constant_bitrate;
  const std::int64_t nominal_rate = vbr ? (mpeg1 ? 0 : level->max_bit_rate) : peak_bit_rate(settings);
  const std::int64_t rate_units = vbr && mpeg1 ? 0x3FFFF : (nominal_rate + 399) / 400;
  const std::int64_t vbv_units = (fields.vbv_bits + 16383) / 16384;

  out.put_start_code(kSequenceHeaderCode);
  out.put(settings.width & 0xFFF, 12);
  out.put(settings.height & 0xFFF, 12);
  out.put(1, 4);  // square samples (MPEG-2 aspect_ratio_information 1, MPEG-1 pel aspect 1.0)
  out.put(frame_rate_code(settings.fps_numerator, settings.fps_denominator), 4);
  out.put(static_cast<std::uint32_t>(rate_units & 0x3FFFF), 18);
  out.put(1, 1);  // marker
  out.put(static_cast<std::uint32_t>(vbv_units & 0x3FF), 10);
  out.put(0, 1);  // constrained_parameters_flag
  auto put_matrix = [&](bool custom, const QuantiserMatrix& matrix) {
    out.put(custom ? 1 : 0, 1);
    if (custom)
      for (int i = 0; i < 64; ++i) out.put(matrix[kZigzagScan[i]], 8);
  };
  put_matrix(*fields.intra_matrix != kDefaultIntraMatrix, *fields.intra_matrix);
  put_matrix(*fields.non_intra_matrix != kDefaultNonIntraMatrix, *fields.non_intra_matrix);

  if (!mpeg1) {
    out.put_start_code(kExtensionStartCode);
    out.put(1, 4);  // sequence extension
    out.put(static_cast<std::uint32_t>(level->profile_and_level), 8);
    out.put(1, 1);  // progressive_sequence
    out.put(1, 2);  // chroma_format 4:2:0
    out.put((settings.width >> 12) & 3, 2);
    out.put((settings.height >> 12) & 3, 2);
    out.put(static_cast<std::uint32_t>((rate_units >> 18) & 0xFFF), 12);
    out.put(1, 1);  // marker
    out.put(static_cast<std::uint32_t>((vbv_units >> 10) & 0xFF), 8);
    out.put(settings.anchor_distance == 1 ? 1 : 0, 1);  // low_delay
    out.put(0, 2);  // frame_rate_extension_n
    out.put(0, 5);  // frame_rate_extension_d
  }
}

void write_gop_header(BitWriter& out, int frames_since_start, double frame_rate, bool closed) {
  // time_code of the GOP's first picture in display order (non-drop-frame).
  const int rounded_fps = static_cast<int>(std::lround(frame_rate));
  const std::int64_t seconds_total = frames_since_start / rounded_fps;
  out.put_start_code(kGroupStartCode);
  out.put(0, 1);  // drop_frame_flag
  out.put(static_cast<std::uint32_t>((seconds_total / 3600) % 24), 5);
  out.put(static_cast<std::uint32_t>((seconds_total / 60) % 60), 6);
  out.put(1, 1);  // marker
  out.put(static_cast<std::uint32_t>(seconds_total % 60), 6);
  out.put(static_cast<std::uint32_t>(frames_since_start % rounded_fps), 6);
  out.put(closed ? 1 : 0, 1);
  out.put(0, 1);  // broken_link
}

void write_picture_header(BitWriter& out, const PictureHeaderFields& fields, const EncoderSettings& settings) {
  const bool mpeg1 = settings.standard == VideoStandard::mpeg1;
  const char type = fields.type;
  const int picture_type_code = type == 'I' ? 1 : type == 'P' ? 2 : 3;
  out.put_start_code(kPictureStartCode);
  out.put(static_cast<std::uint32_t>(fields.temporal_reference & 0x3FF), 10);
  out.put(picture_type_code, 3);
  out.put(static_cast<std::uint32_t>(fields.vbv_delay), 16);
  if (type == 'P' || type == 'B') {
    out.put(0, 1);  // full_pel_forward_vector
    out.put(mpeg1 ? fields.forward_f_code[0] : 7, 3);
  }
  if (type == 'B') {
    out.put(0, 1);  // full_pel_backward_vector
    out.put(mpeg1 ? fields.backward_f_code[0] : 7, 3);
  }
  out.put(0, 1);  // extra_bit_picture
  if (!mpeg1) {
    const bool forward = fields.forward;
    const bool backward = type == 'B';
    out.put_start_code(kExtensionStartCode);
    out.put(8, 4);  // picture coding extension
    out.put(forward ? fields.forward_f_code[0] : 15, 4);
    out.put(forward ? fields.forward_f_code[1] : 15, 4);
    out.put(backward ? fields.backward_f_code[0] : 15, 4);
    out.put(backward ? fields.backward_f_code[1] : 15, 4);
    out.put(static_cast<std::uint32_t>(settings.intra_dc_precision_bits - 8), 2);
    out.put(3, 2);  // picture_structure: frame
    out.put(0, 1);  // top_field_first
    out.put(1, 1);  // frame_pred_frame_dct
    out.put(0, 1);  // concealment_motion_vectors
    out.put(settings.nonlinear_qscale ? 1 : 0, 1);
    out.put(settings.intra_vlc_format ? 1 : 0, 1);
    out.put(0, 1);  // alternate_scan
    out.put(0, 1);  // repeat_first_field
    out.put(1, 1);  // chroma_420_type (= progressive_frame)
    out.put(1, 1);  // progressive_frame
    out.put(0, 1);  // composite_display_flag
  }
}

void write_sequence_end(BitWriter& out) { out.put_start_code(kSequenceEndCode); }

}  // namespace r2m::codec::encoder

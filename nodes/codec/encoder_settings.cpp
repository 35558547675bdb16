#include <algorithm>
#include <string>

#include "nodes/codec/encoder_settings.h"

namespace r2m::codec {
namespace encoder {

std::int64_t peak_bit_rate(const EncoderSettings& s) {
  std::int64_t peak = s.bit_rate;
  for (std::int64_t rate : s.bitrate_schedule) peak = std::max(peak, rate);
  return peak;
}

const MpegLevel* choose_level(const EncoderSettings& s) {
  if (s.standard == VideoStandard::mpeg1) return &kMpeg1Limits;
  const double fps = static_cast<double>(s.fps_numerator) / std::max(1, s.fps_denominator);
  for (const MpegLevel& level : kMpeg2Levels) {
    if (s.width <= level.max_width && s.height <= level.max_height && fps <= level.max_frame_rate + 1e-9 &&
        static_cast<double>(s.width) * s.height * fps <= level.max_luma_rate &&
        peak_bit_rate(s) <= level.max_bit_rate && s.vbv_buffer_bits <= level.max_vbv_bits)
      return &level;
  }
  return nullptr;
}

}  // namespace encoder

std::vector<std::string> EncoderSettings::validate() const {
  using encoder::choose_level, encoder::peak_bit_rate, encoder::round_up_16;
  std::vector<std::string> errors;
  const bool mpeg1 = standard == VideoStandard::mpeg1;
  if (macroblock_multipliers && !publish_luma_dct)
    errors.push_back("adaptive quantisation (macroblock_multipliers) needs publish_luma_dct");
  if (width <= 0 || height <= 0) errors.push_back("frame size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  if (width % 2 != 0 || height % 2 != 0)
    errors.push_back("frame size must be even for 4:2:0 chroma, got " + std::to_string(width) + "x" + std::to_string(height));
  if (mpeg1 && (width > 4095 || height > 2800)) errors.push_back("MPEG-1 frame size is limited to 4095x2800");
  if (frame_rate_code(fps_numerator, fps_denominator) == 0)
    errors.push_back("frame rate " + std::to_string(fps_numerator) + "/" + std::to_string(fps_denominator) +
                     " is not an MPEG frame rate (24000/1001, 24, 25, 30000/1001, 30, 50, 60000/1001, 60)");
  if (gop_size < 1) errors.push_back("GOP size N must be at least 1, got " + std::to_string(gop_size));
  if (anchor_distance < 1) errors.push_back("anchor distance M must be at least 1, got " + std::to_string(anchor_distance));
  if (anchor_distance > gop_size && gop_size >= 1)
    errors.push_back("anchor distance M = " + std::to_string(anchor_distance) + " exceeds the GOP size N = " + std::to_string(gop_size));
  if (mpeg1 && anchor_distance > 1) errors.push_back("MPEG-1 mode codes I and P pictures only: set anchor_distance (M) to 1");
  if (mpeg1 && nonlinear_qscale) errors.push_back("MPEG-1 has no non-linear quantiser scale");
  if (mpeg1 && intra_vlc_format) errors.push_back("MPEG-1 has no intra VLC format (Table B.15)");
  if (mpeg1 && intra_dc_precision_bits != 8) errors.push_back("MPEG-1 intra DC precision is 8 bits");
  if (!mpeg1 && (intra_dc_precision_bits < 8 || intra_dc_precision_bits > 10))
    errors.push_back("intra DC precision must be 8..10 bits, got " + std::to_string(intra_dc_precision_bits));
  const bool nonlinear = nonlinear_qscale && !mpeg1;
  if (!is_legal_quantiser_scale(qscale, nonlinear))
    errors.push_back("qscale " + std::to_string(qscale) +
                     (nonlinear ? " is not a non-linear quantiser_scale (1..112, Table 7-6)"
                                : " is not a linear quantiser_scale (even, 2..62)"));
  for (const auto* matrix : {&intra_matrix, &non_intra_matrix}) {
    if (!matrix->has_value()) continue;
    for (std::uint8_t weight : **matrix)
      if (weight == 0) {
        errors.push_back("quantiser matrix weights must be 1..255");
        break;
      }
  }
  if (intra_matrix && (*intra_matrix)[0] != 8) errors.push_back("the intra matrix's DC weight must be 8");
  if (motion_candidates < 1 || motion_candidates > 7)
    errors.push_back("motion_candidates must be 1..7, got " + std::to_string(motion_candidates));
  if (min_qscale > max_qscale) errors.push_back("min_qscale exceeds max_qscale");
  if (max_qscale_step < 0 || max_qscale_step > 31)
    errors.push_back("max_qscale_step must be 0..31 quantiser_scale codes, got " + std::to_string(max_qscale_step));
  if (bit_rate < 0) errors.push_back("bit_rate must not be negative");
  for (std::int64_t rate : bitrate_schedule)
    if (rate <= 0) {
      errors.push_back("bitrate_schedule entries must be positive");
      break;
    }
  if (rate_control == RateControlMode::constant_bitrate && bit_rate <= 0)
    errors.push_back("CBR needs a positive bit_rate");
  if (errors.empty()) {
    const MpegLevel* level = choose_level(*this);
    if (level == nullptr) {
      const double fps = static_cast<double>(fps_numerator) / fps_denominator;
      errors.push_back("no MPEG-2 Main Profile level (up to High: 1920x1152, 62668800 luma samples/s, 80 Mbit/s, "
                       "VBV 9781248 bits) holds " + std::to_string(width) + "x" + std::to_string(height) + " at " +
                       std::to_string(fps) + " fps and " + std::to_string(peak_bit_rate(*this)) + " bit/s");
    } else if (mpeg1 && peak_bit_rate(*this) > level->max_bit_rate) {
      errors.push_back("bit rate exceeds what the MPEG-1 sequence header can carry (" +
                       std::to_string(level->max_bit_rate) + " bit/s)");
    } else if (mpeg1 && vbv_buffer_bits > level->max_vbv_bits) {
      errors.push_back("VBV buffer exceeds what the MPEG-1 sequence header can carry (" +
                       std::to_string(level->max_vbv_bits) + " bits)");
    } else if (rate_control == RateControlMode::constant_bitrate) {
      const int macroblocks = round_up_16(width) / 16 * (round_up_16(height) / 16);
      const std::int64_t vbv = vbv_buffer_bits > 0 ? vbv_buffer_bits : std::min(level->max_vbv_bits, bit_rate);
      // An I-picture coded with DC only still costs about 64 bits per macroblock.
      if (vbv < 64 * macroblocks)
        errors.push_back("VBV buffer of " + std::to_string(vbv) + " bits cannot hold a minimal I-picture of " +
                         std::to_string(64 * macroblocks) + " bits");
      std::int64_t lowest = bit_rate;
      for (std::int64_t rate : bitrate_schedule) lowest = std::min(lowest, rate);
      const double fps = static_cast<double>(fps_numerator) / fps_denominator;
      if (lowest / fps * gop_size < 64.0 * macroblocks)
        errors.push_back("bit rate " + std::to_string(lowest) + " bit/s is too low to code one minimal I-picture per GOP");
    }
  }
  return errors;
}

}  // namespace r2m::codec

#pragma once
// render2mpeg's own MPEG-2 (ISO/IEC 13818-2 MP@ML/H-14/HL, 4:2:0, progressive frame
// pictures) and MPEG-1 (ISO/IEC 11172-2, I and P pictures) video encoder. It does no motion
// search: per macroblock it derives a few candidate vectors from the renderer's exact
// per-pixel motion toward each reference picture and picks by SAD on the reconstruction. It
// asks the renderer for that motion only at the rows it summarises (every eighth), once per
// picture and reference.
//
// Frames are pushed in display order; coded pictures come out in coded order (B-pictures
// wait for their next anchor). The luma DCT of each pushed frame is returned at once, for
// the perceptual model, before any reordering delay.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "nodes/camera/motion_field.h"
#include "nodes/codec/coded_picture.h"
#include "nodes/codec/quantiser.h"
#include "nodes/image/yuv_frame.h"
#include "nodes/masking/luma_dct.h"

namespace r2m::codec {

// The encoder fills the masking model's view of a frame's DCT as it codes the frame.
using masking::LumaDct;

enum class RateControlMode { constant_qscale, constant_bitrate };

struct EncoderSettings {
  VideoStandard standard = VideoStandard::mpeg2;
  int width = 0;   // luma samples, even; padded internally to whole macroblocks
  int height = 0;
  int fps_numerator = 30;  // must be one of the MPEG frame rates (23.976 ... 60)
  int fps_denominator = 1;

  int gop_size = 12;         // N: distance between I-pictures (1: I only)
  int anchor_distance = 3;   // M: distance between anchors (1: no B-pictures)
  bool closed_gop = false;   // closed: B-pictures before an I in display order predict only backward

  // quantiser_scale (the paper's qscale): step = matrix * qscale / 16. Linear scale type:
  // 2..62 even; non-linear: one of 1..112 from Table 7-6. Constant in constant_qscale mode,
  // the starting value under CBR.
  int qscale = 8;
  bool nonlinear_qscale = false;  // q_scale_type (MPEG-2 only)
  bool intra_vlc_format = false;  // Table B.15 for intra AC coefficients (MPEG-2 only)
  int intra_dc_precision_bits = 8;  // 8..10 (MPEG-2), 8 (MPEG-1)
  std::optional<QuantiserMatrix> intra_matrix;      // natural order; default: the standard's
  std::optional<QuantiserMatrix> non_intra_matrix;  // natural order; default: flat 16

  RateControlMode rate_control = RateControlMode::constant_qscale;
  std::int64_t bit_rate = 0;          // CBR target, bits/s; also the header's nominal rate
  std::int64_t vbv_buffer_bits = 0;   // 0: the level's maximum, capped at one second of bit_rate
  // Per-frame target bitrate (a bandwidth trace) indexed by display frame counted from the
  // first frame pushed; frames past its end keep the last value. Empty: bit_rate throughout.
  std::vector<std::int64_t> bitrate_schedule;
  int min_qscale = 1;    // CBR clamp (snapped to legal values)
  int max_qscale = 112;
  // CBR: the most quantiser_scale_code may change from one coded picture to the next (0: no
  // limit); a picture the VBV cannot hold within it is coded with less, or repeated. For live
  // streams, whose target follows the network: without it a target that halves doubles the
  // qscale at once (quality pumping).
  int max_qscale_step = 0;

  int motion_candidates = 5;      // candidate vectors evaluated per macroblock and reference
  bool half_pel_refinement = true;
  int intra_bias = 512;           // SAD advantage an inter mode needs over intra activity
  // Publish every frame's luma DCT (PushResult::luma_dct) for the perceptual model. Off, only
  // intra macroblocks are transformed, and luma_dct stays null.
  bool publish_luma_dct = true;
  // With publish_luma_dct: also requantise every block into LumaDct::dequantized (c~), which
  // only the quantization-dependent masking reads. Off, `dequantized` stays empty and the
  // published DCT costs half the stores and none of the requantisation.
  bool publish_dequantised = true;
  // Per-macroblock adaptive quantisation: given a pushed frame's luma DCT (original
  // coefficients filled, `dequantized` not yet), returns one quantiser_scale multiplier per
  // macroblock (raster order). The frame is then coded as with a QuantiserMap of multiplier x
  // the picture's qscale, and its published LumaDct carries the snapped per-macroblock scales
  // with `dequantized` at those scales (if publish_dequantised). Needs publish_luma_dct;
  // overrides push()'s map.
  std::function<std::vector<float>(const LumaDct&)> macroblock_multipliers;

  // Human-readable reasons these settings cannot be encoded; empty when they can.
  std::vector<std::string> validate() const;
};

// Optional per-macroblock quantiser_scale map (macroblocks_x * macroblocks_y, raster order
// over the padded frame). In constant_qscale mode the values are used as they are (snapped
// to legal scales); under CBR they are rescaled so their mean is the rate control's choice.
struct QuantiserMap {
  int macroblocks_x = 0;
  int macroblocks_y = 0;
  std::vector<float> quantiser_scale;
};

struct PushResult {
  std::shared_ptr<const LumaDct> luma_dct;  // the pushed frame's (null from flush(), or if not published)
  std::vector<CodedPicture> pictures;       // coded order
  std::vector<std::shared_ptr<const image::YuvFrame>> reconstructions;  // one per picture, cropped
  // From flush() only: the sequence_end_code when no picture was left to carry it (otherwise
  // it ends the last picture's bytes). Write it after the last picture.
  std::vector<std::uint8_t> end_of_sequence;
};

struct EncoderStatistics {
  std::int64_t intra_macroblocks = 0;
  std::int64_t forward_macroblocks = 0;
  std::int64_t backward_macroblocks = 0;
  std::int64_t bidirectional_macroblocks = 0;
  std::int64_t skipped_macroblocks = 0;
  std::int64_t reencoded_pictures = 0;  // CBR pictures re-coded to keep the VBV from underflowing
  std::int64_t repeated_pictures = 0;   // CBR pictures coded as a repeat of their reference (nothing more fitted)
  std::int64_t vbv_underflows = 0;      // CBR pictures that did not fit even as a repeat (sent all the same)
  std::int64_t stuffing_bytes = 0;      // CBR stuffing that kept the VBV from overflowing
  std::vector<double> vbv_fullness_before_removal;  // bits, per coded picture (CBR)
  std::vector<std::int64_t> picture_bits;           // per coded picture
};

class MpegEncoder {
 public:
  // Throws std::invalid_argument listing validate()'s errors.
  explicit MpegEncoder(EncoderSettings settings);
  ~MpegEncoder();
  MpegEncoder(const MpegEncoder&) = delete;
  MpegEncoder& operator=(const MpegEncoder&) = delete;

  // `frame` is the display index: the first push may start anywhere, each later one must
  // follow the previous (GOPs count from the first). `motion` may be null
  // (only the zero vector and neighbours are tried then).
  PushResult push(int frame, std::shared_ptr<const image::YuvFrame> picture,
                  std::shared_ptr<const camera::MotionSource> motion,
                  std::shared_ptr<const QuantiserMap> quantiser_map = nullptr);
  // Codes the frames still waiting (the last becomes a P-picture) and ends the sequence.
  PushResult flush();

  // Overrides the CBR target from the next coded picture on (a live bandwidth trace).
  void set_target_bitrate(std::int64_t bits_per_second);

  StreamInfo info() const;
  const EncoderSettings& settings() const;
  const EncoderStatistics& statistics() const;
  // MPEG-2 level chosen from the settings: "main", "high-1440" or "high" ("" for MPEG-1).
  std::string level_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace r2m::codec

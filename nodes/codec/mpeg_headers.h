#pragma once
// The MPEG video headers above the slices: sequence header (and MPEG-2's sequence extension),
// group of pictures, picture header (and MPEG-2's picture coding extension), sequence end.
#include <array>
#include <cstdint>

#include "nodes/codec/bit_writer.h"
#include "nodes/codec/mpeg_encoder.h"
#include "nodes/codec/mpeg_levels.h"
#include "nodes/codec/quantiser.h"

namespace r2m::codec::encoder {

struct SequenceHeaderFields {
  const EncoderSettings* settings = nullptr;
  const MpegLevel* level = nullptr;
  std::int64_t vbv_bits = 0;
  bool constant_bitrate = false;
  const QuantiserMatrix* intra_matrix = nullptr;
  const QuantiserMatrix* non_intra_matrix = nullptr;
};
void write_sequence_header(BitWriter& out, const SequenceHeaderFields& fields);

// time_code of the GOP's first picture, `frames_since_start` after the stream's first.
void write_gop_header(BitWriter& out, int frames_since_start, double frame_rate, bool closed);

struct PictureHeaderFields {
  char type = 'I';
  int temporal_reference = 0;  // display position in the GOP
  int vbv_delay = 0xFFFF;
  bool forward = false;   // MPEG-2: has forward f_codes (P-pictures, B-pictures with a forward reference)
  std::array<int, 2> forward_f_code{1, 1};
  std::array<int, 2> backward_f_code{1, 1};
};
void write_picture_header(BitWriter& out, const PictureHeaderFields& fields, const EncoderSettings& settings);

void write_sequence_end(BitWriter& out);

}  // namespace r2m::codec::encoder

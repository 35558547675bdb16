#pragma once
// What both encoder nodes (mpeg_encode, ffmpeg_encode) report of the pictures a frame's
// message carries, so that r2m compare and bench read the same figures from either.
#include <cstddef>
#include <string>

#include "graph/node.h"
#include "nodes/codec/coded_picture.h"

namespace r2m::codec {

// Frame stats of one picture, at its display frame: picture_type, bits, qscale, psnr_y.
// Returns its bits.
inline double report_picture(graph::Context& context, const CodedPicture& picture) {
  const double bits = 8.0 * static_cast<double>(picture.bytes.size());
  context.frame_stat("picture_type", std::string(1, picture.picture_type), picture.display_index);
  context.frame_stat("bits", bits, picture.display_index);
  context.frame_stat("qscale", static_cast<double>(picture.quantiser_scale), picture.display_index);
  context.frame_stat("psnr_y", picture.psnr_y, picture.display_index);
  return bits;
}

// The message's counters: pictures and bits.
inline void report_message(graph::Context& context, std::size_t pictures, double bits) {
  context.counter("pictures", static_cast<double>(pictures));
  context.counter("bits", bits);
}

}  // namespace r2m::codec

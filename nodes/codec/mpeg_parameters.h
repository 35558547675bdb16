#pragma once
// The parameters both MPEG encoder nodes take (mpeg_encode, ours; ffmpeg_encode, libavcodec's),
// declared once so that their names, defaults and ranges cannot drift apart. A range is what
// the MPEG syntax can carry, the widest either encoder can code; what one encoder cannot do
// within it (ffmpeg_encode has no non-linear quantiser scale, a level caps the bit rate) its
// settings check reports, naming the parameter. A node passes its own doc where the two
// encoders treat a value differently.
#include <string_view>

#include "graph/parameters.h"
#include "nodes/codec/mpeg_levels.h"

namespace r2m::codec::mpeg_parameters {

inline graph::ParamSpec standard(std::string_view doc = "which video standard to code") {
  return {.name = "standard", .kind = graph::ParamKind::choice, .default_value = "mpeg2",
          .choices = {"mpeg2", "mpeg1"}, .doc = doc};
}

// quantiser_scale, not its code: 1..112 holds both scale types (linear: even 2..62 in MPEG-2,
// 1..31 in MPEG-1; non-linear: Table 7-6's 1..112).
inline graph::ParamSpec qscale(std::string_view doc) {
  return {.name = "qscale", .kind = graph::ParamKind::integer, .default_value = "16", .min = 1, .max = 112, .doc = doc};
}

// Up to the most MPEG-1's header carries; MPEG-2's levels stop below it (80 Mbit/s at High).
inline graph::ParamSpec bitrate(std::string_view doc, bool schedulable) {
  return {.name = "bitrate", .kind = graph::ParamKind::real, .default_value = "0", .min = 0,
          .max = static_cast<double>(kMpeg1Limits.max_bit_rate), .doc = doc, .schedulable = schedulable};
}

// Up to the most MPEG-1's 10-bit vbv_buffer_size holds; MPEG-2's levels hold less.
inline graph::ParamSpec vbv_buffer(std::string_view doc) {
  return {.name = "vbv_buffer", .kind = graph::ParamKind::real, .default_value = "0", .min = 0,
          .max = static_cast<double>(kMpeg1Limits.max_vbv_bits), .doc = doc};
}

inline graph::ParamSpec gop_n() {
  return {.name = "gop.n", .kind = graph::ParamKind::integer, .default_value = "12", .min = 1, .max = 1000,
          .doc = "pictures from one I-picture to the next"};
}

// 16 B-pictures in a row at most: libavcodec's bound (MAX_B_FRAMES), ours too so that a pipeline
// runs with either encoder.
inline graph::ParamSpec gop_m() {
  return {.name = "gop.m", .kind = graph::ParamKind::integer, .default_value = "3", .min = 1, .max = 17,
          .doc = "anchor distance: M - 1 B-pictures between I/P-pictures"};
}

inline graph::ParamSpec gop_closed(std::string_view doc) {
  return {.name = "gop.closed", .kind = graph::ParamKind::boolean, .default_value = "false", .doc = doc};
}

}  // namespace r2m::codec::mpeg_parameters

#pragma once
// What the MPEG encoder's settings ask of the stream: the level that holds them and the peak
// bit rate they are judged by. EncoderSettings::validate() is defined beside these.
#include <cstdint>

#include "nodes/codec/mpeg_encoder.h"
#include "nodes/codec/mpeg_levels.h"

namespace r2m::codec::encoder {

inline int round_up_16(int value) { return (value + 15) & ~15; }

// The largest of bit_rate and the schedule's rates.
std::int64_t peak_bit_rate(const EncoderSettings& s);
// The smallest MPEG-2 level that holds the settings (MPEG-1: its header's limits); null if none.
const MpegLevel* choose_level(const EncoderSettings& s);

}  // namespace r2m::codec::encoder

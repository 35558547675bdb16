#pragma once
// What an MPEG stream may be: the MPEG-2 Main Profile levels (ISO/IEC 13818-2 Table 8-10 ff.),
// the bounds of MPEG-1's header fields, and the frame rates both standards code (Table 6-4).
// One table for both encoders (ours and the libavcodec baseline), so that their limits agree.
#include <cmath>
#include <cstdint>

namespace r2m::codec {

struct MpegLevel {
  const char* name;
  int profile_and_level;
  int max_width, max_height;
  double max_frame_rate;
  double max_luma_rate;
  std::int64_t max_bit_rate;
  std::int64_t max_vbv_bits;
  int max_horizontal_f_code, max_vertical_f_code;
};

inline constexpr MpegLevel kMpeg2Levels[] = {
    {"main", 0x48, 720, 576, 30, 10368000, 15000000, 1835008, 8, 5},
    {"high-1440", 0x46, 1440, 1152, 60, 47001600, 60000000, 7340032, 9, 5},
    {"high", 0x44, 1920, 1152, 60, 62668800, 80000000, 9781248, 9, 5},
};

// MPEG-1 has no levels; these bound what its header fields can carry: bit_rate in 18 bits of
// 400 bit/s units, of which 0x3FFFF means "variable", and vbv_buffer_size in 10 bits of 16 kbit.
// 2800 lines: slice start codes number at most 175 macroblock rows.
inline constexpr MpegLevel kMpeg1Limits = {"", 0, 4095, 2800, 60, 1e12, 0x3FFFE * 400LL, 1023 * 16384LL, 7, 7};

// The level mpeg12enc.c writes for a picture size (it picks by size alone): the smallest that
// holds it, High beyond.
inline const MpegLevel& mpeg2_level_for_size(int width, int height) {
  for (const MpegLevel& level : kMpeg2Levels)
    if (width <= level.max_width && height <= level.max_height) return level;
  return kMpeg2Levels[2];
}

struct MpegFrameRate {
  int numerator, denominator, code;
};
inline constexpr MpegFrameRate kMpegFrameRates[] = {{24000, 1001, 1}, {24, 1, 2}, {25, 1, 3}, {30000, 1001, 4},
                                                    {30, 1, 5},       {50, 1, 6}, {60000, 1001, 7}, {60, 1, 8}};

// frame_rate_code of numerator/denominator; 0 when it is none of the table's.
inline int frame_rate_code(int numerator, int denominator) {
  for (const MpegFrameRate& rate : kMpegFrameRates)
    if (static_cast<std::int64_t>(rate.numerator) * denominator == static_cast<std::int64_t>(numerator) * rate.denominator)
      return rate.code;
  return 0;
}

// A pipeline's frame rate as the fraction MPEG codes: integers, or the NTSC n*1000/1001. A
// rate MPEG does not code comes back as n/1000, for the settings check to name.
struct FrameRateFraction {
  int numerator, denominator;
};
inline FrameRateFraction mpeg_frame_rate(double fps) {
  const double whole = std::round(fps);
  if (std::abs(fps - whole) < 1e-6) return {static_cast<int>(whole), 1};
  const double ntsc = std::round(fps * 1.001);
  if (std::abs(fps - ntsc * 1000.0 / 1001.0) < 1e-3) return {static_cast<int>(ntsc) * 1000, 1001};
  return {static_cast<int>(std::lround(fps * 1000.0)), 1000};
}

}  // namespace r2m::codec

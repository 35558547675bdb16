#pragma once
// What encoders hand to `mux` (and later the stream server): coded pictures in coded
// (decode) order, each a complete MPEG video access unit including any sequence and GOP
// headers that precede it, with its timestamps in frame units.
#include <cstdint>
#include <string>
#include <vector>

namespace r2m::codec {

enum class VideoStandard { mpeg1, mpeg2 };

struct StreamInfo {
  VideoStandard standard = VideoStandard::mpeg2;
  int width = 0;
  int height = 0;
  int fps_numerator = 30;
  int fps_denominator = 1;
  std::int64_t bit_rate = 0;  // nominal bits per second written into the sequence header (0: VBR)
  int max_b_frames = 0;       // M - 1: how far decode order runs ahead of display order
};

struct CodedPicture {
  int display_index = 0;       // frame index in display order
  char picture_type = 'I';     // 'I', 'P' or 'B'
  std::int64_t pts = 0;        // presentation time, in frames
  std::int64_t dts = 0;        // decode time, in frames (dts <= pts)
  int quantiser_scale = 0;     // the quantiser_scale (paper's qscale) used for the picture (mean if it varied per macroblock)
  double psnr_y = 0.0;         // reconstruction against the source frame, luma, dB
  bool repeated = false;       // coded as a repeat of its reference: the rate control afforded nothing more
  std::vector<std::uint8_t> bytes;  // the access unit
};

// One message on an encoder's `stream` port: the pictures that became ready when the frame
// of this message arrived (none while B-pictures wait for their next anchor, several when
// that anchor arrives or the stream is flushed).
struct CodedPictures {
  StreamInfo info;
  std::vector<CodedPicture> pictures;
};

}  // namespace r2m::codec

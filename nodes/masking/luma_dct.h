#pragma once
// The encoder's DCT view of one frame, published for the perceptual model (ALGORITHMS.md §5)
// so that it never recomputes a transform the encoder already did.
//
// Layout: luma only, 8x8 blocks in raster order over the frame (block (bx, by) at index
// by * blocks_x + bx), 64 coefficients per block in natural order: index v * 8 + u, v the
// vertical and u the horizontal frequency. The transform is the orthonormal 2-D DCT-II of
// the 8-bit luma samples without level shift, so DC = 8 x the block mean.
#include <array>
#include <cstdint>
#include <vector>

namespace r2m::masking {

// ISO/IEC 13818-2 §6.3.11 default intra quantiser matrix, natural order (index v * 8 + u):
// the encoder quantises with it and the perceptual model reads its steps.
inline constexpr std::array<std::uint8_t, 64> mpeg2_default_intra_matrix = {
    8,  16, 19, 22, 26, 27, 29, 34,  //
    16, 16, 22, 24, 27, 29, 34, 37,  //
    19, 22, 26, 27, 29, 34, 34, 38,  //
    22, 22, 26, 27, 29, 34, 37, 40,  //
    22, 26, 27, 29, 32, 35, 40, 48,  //
    26, 27, 29, 32, 35, 40, 48, 58,  //
    26, 27, 29, 34, 38, 46, 56, 69,  //
    27, 29, 35, 38, 46, 56, 69, 83};

struct LumaDct {
  int width = 0;   // luma samples
  int height = 0;
  int blocks_x() const { return width / 8; }
  int blocks_y() const { return height / 8; }
  int frame = 0;            // display index of the frame these blocks came from
  int quantiser_scale = 0;  // the paper's qscale (MPEG quantiser_scale) this frame is coded with
  int intra_dc_precision_bits = 8;
  std::array<std::uint8_t, 64> intra_matrix{};  // natural order, as used by the encoder
  std::vector<float> original;     // c: coefficients of the source frame
  std::vector<float> dequantized;  // c~: c after intra quantisation and dequantisation at quantiser_scale
  // Per-macroblock quantiser_scale (16x16 macroblocks, raster order over width/16 x height/16)
  // when the encoder adapts it per macroblock; `dequantized` then uses each macroblock's own
  // scale, and `quantiser_scale` is their rounded mean. Empty: quantiser_scale everywhere.
  std::vector<int> macroblock_quantiser_scale;
  // Where the frame sits in its GOP, for models that treat picture types differently:
  // 'I', 'P' or 'B' as the GOP pattern assigns it (the last frame of a stream, coded as a P
  // when it would have been a B, still says 'B'), its display position counted from the
  // GOP's I-picture, and the pattern (N, M).
  char picture_type = 'I';
  int gop_position = 0;
  int gop_size = 1;
  int anchor_distance = 1;
};

}  // namespace r2m::masking

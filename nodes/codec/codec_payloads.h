#pragma once
// Payload types of the codec stage: what the encoders (mpeg_encode, ffmpeg_encode) send to the
// sinks and the perceptual model, and the live bitrate target mpeg_encode takes in.
#include <memory>
#include <vector>

#include "graph/payload.h"
#include "nodes/codec/coded_picture.h"
#include "nodes/image/yuv_frame.h"
#include "nodes/masking/luma_dct.h"

namespace r2m::codec {

// The encoder's reconstructions of the pictures coded in one frame's message (what a
// decoder will show), by display index, in coded order.
struct Reconstructions {
  std::vector<int> display_indices;
  std::vector<std::shared_ptr<const image::YuvFrame>> frames;
};

// A CBR target that changes while the run goes on (a streaming client's measured bandwidth):
// mpeg_encode's optional `bitrate` input, applied from the next coded picture on.
struct TargetBitrate {
  double bits_per_second = 0.0;
};

}  // namespace r2m::codec

R2M_PAYLOAD_TYPE(r2m::codec::CodedPictures, "coded_pictures",
                 "coded MPEG pictures in decode order with pts/dts, picture type, qscale and PSNR, plus the stream's info")
R2M_PAYLOAD_TYPE(r2m::codec::Reconstructions, "reconstructions",
                 "decoder-exact reconstructions of the pictures coded this frame, by display index")
R2M_PAYLOAD_TYPE(r2m::codec::TargetBitrate, "bitrate", "a CBR target in bit/s set during the run")
R2M_PAYLOAD_TYPE(r2m::masking::LumaDct, "luma_dct",
                 "luma DCT of a frame as the encoder saw it: original and dequantised coefficients, qscale, matrix")

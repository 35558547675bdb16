#pragma once
// Frames padded to whole macroblocks (edge samples repeated), the MPEG encoder's working
// format: image::YuvFrames of the coded size, so that frames already whole macroblocks are used
// and handed out without copies. Also the pool that hands large per-frame buffers out again.
#include <cstdint>
#include <memory>
#include <vector>

#include "nodes/image/yuv_frame.h"

namespace r2m::codec::encoder {

// A view of one plane. Writable only through frames the encoder allocated itself.
struct Plane {
  std::uint8_t* samples = nullptr;
  int width = 0;
  int height = 0;
  std::uint8_t* at(int x, int y) const { return samples + static_cast<std::size_t>(y) * width + x; }
};

struct PaddedFrame {
  std::shared_ptr<const image::YuvFrame> image;
  Plane y, cb, cr;

  explicit PaddedFrame(std::shared_ptr<const image::YuvFrame> coded);
};

// Hands out buffers again once every consumer has released them, so the large per-frame
// outputs (reconstructions, luma DCTs) do not cost fresh pages and page faults each frame.
template <typename T>
class Recycler {
 public:
  template <typename Make>
  std::shared_ptr<T> get(Make make) {
    // use_count() == 1: only this pool holds it, and nobody can take a new reference but us.
    for (auto& item : items_)
      if (item.use_count() == 1) return item;
    auto fresh = make();
    if (items_.size() < kKept) items_.push_back(fresh);
    return fresh;
  }

 private:
  static constexpr std::size_t kKept = 12;
  std::vector<std::shared_ptr<T>> items_;
};

using FrameRecycler = Recycler<image::YuvFrame>;

std::shared_ptr<PaddedFrame> allocate_frame(FrameRecycler& pool, int coded_width, int coded_height);
// `source` itself when it is whole macroblocks already, else a padded copy.
std::shared_ptr<PaddedFrame> pad_frame(std::shared_ptr<const image::YuvFrame> source, int coded_width,
                                       int coded_height, FrameRecycler& pool);
// The top-left width x height of `frame` (the frame itself when it is that size).
std::shared_ptr<const image::YuvFrame> crop_frame(const PaddedFrame& frame, int width, int height);
double luma_psnr(const image::YuvFrame& source, const PaddedFrame& reconstruction);

}  // namespace r2m::codec::encoder

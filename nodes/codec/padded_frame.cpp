#include "nodes/codec/padded_frame.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace r2m::codec::encoder {
namespace {

void pad_plane(const std::uint8_t* source, int width, int height, const Plane& plane) {
  for (int y = 0; y < plane.height; ++y) {
    const std::uint8_t* row = source + static_cast<std::size_t>(std::min(y, height - 1)) * width;
    std::uint8_t* out = plane.at(0, y);
    std::memcpy(out, row, width);
    std::memset(out + width, row[width - 1], plane.width - width);
  }
}

}  // namespace

PaddedFrame::PaddedFrame(std::shared_ptr<const image::YuvFrame> coded) : image(std::move(coded)) {
  auto view = [](const std::vector<std::uint8_t>& samples, int w, int h) {
    return Plane{const_cast<std::uint8_t*>(samples.data()), w, h};
  };
  y = view(image->y, image->width, image->height);
  cb = view(image->cb, image->chroma_width(), image->chroma_height());
  cr = view(image->cr, image->chroma_width(), image->chroma_height());
}

std::shared_ptr<PaddedFrame> allocate_frame(FrameRecycler& pool, int coded_width, int coded_height) {
  return std::make_shared<PaddedFrame>(
      pool.get([&] { return std::make_shared<image::YuvFrame>(coded_width, coded_height); }));
}

std::shared_ptr<PaddedFrame> pad_frame(std::shared_ptr<const image::YuvFrame> source, int coded_width,
                                       int coded_height, FrameRecycler& pool) {
  if (source->width == coded_width && source->height == coded_height)
    return std::make_shared<PaddedFrame>(std::move(source));
  auto frame = allocate_frame(pool, coded_width, coded_height);
  pad_plane(source->y.data(), source->width, source->height, frame->y);
  pad_plane(source->cb.data(), source->chroma_width(), source->chroma_height(), frame->cb);
  pad_plane(source->cr.data(), source->chroma_width(), source->chroma_height(), frame->cr);
  return frame;
}

std::shared_ptr<const image::YuvFrame> crop_frame(const PaddedFrame& frame, int width, int height) {
  if (frame.image->width == width && frame.image->height == height) return frame.image;
  auto out = std::make_shared<image::YuvFrame>(width, height);
  for (int y = 0; y < height; ++y) std::memcpy(out->y.data() + static_cast<std::size_t>(y) * width, frame.y.at(0, y), width);
  for (int y = 0; y < height / 2; ++y) {
    std::memcpy(out->cb.data() + static_cast<std::size_t>(y) * (width / 2), frame.cb.at(0, y), width / 2);
    std::memcpy(out->cr.data() + static_cast<std::size_t>(y) * (width / 2), frame.cr.at(0, y), width / 2);
  }
  return out;
}

double luma_psnr(const image::YuvFrame& source, const PaddedFrame& reconstruction) {
  double squared = 0;
  for (int y = 0; y < source.height; ++y) {
    const std::uint8_t* a = source.y.data() + static_cast<std::size_t>(y) * source.width;
    const std::uint8_t* b = reconstruction.y.at(0, y);
    std::int32_t row = 0;  // 255^2 * 4096 still fits: integer lanes vectorise
    for (int x = 0; x < source.width; ++x) {
      const int d = a[x] - b[x];
      row += d * d;
    }
    squared += row;
  }
  const double mse = squared / (static_cast<double>(source.width) * source.height);
  return mse <= 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

}  // namespace r2m::codec::encoder

#pragma once
// Bands of pixel rows: how a frame is split between the processes of a distributed run
// (README "Distributed runs"). A node that renders by band computes only the rows of its
// Context::band(); the framework exchanges the rows of its outputs between the processes
// after it ran, so every process then holds the whole image, and the rest of the pipeline
// runs on every process as it would in one. Bands are whole macroblock rows (16 pixels),
// the grid of the nodes' tasks and of the encoder's slices.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace r2m::graph {

inline constexpr int kBandRowAlignment = 16;

// Pixel rows [begin, end) of a frame; the default is every row.
struct RowBand {
  int begin = 0;
  int end = 1 << 30;

  // The band's rows that exist in an image `height` rows high.
  RowBand clamped(int height) const { return {begin < height ? begin : height, end < height ? end : height}; }
  bool contains(int row) const { return row >= begin && row < end; }
  int rows() const { return end > begin ? end - begin : 0; }
  bool operator==(const RowBand&) const = default;
};

// The rows of one payload as bytes, for the exchange: `rows` rows of `row_bytes` bytes each,
// row 0 first. A payload type that nodes may render by band declares how to find them.
struct RowSpan {
  std::byte* first = nullptr;
  std::size_t row_bytes = 0;
  int rows = 0;
};

// Band per process: equal shares of the macroblock rows when `costs` is empty, otherwise
// shares of equal cost. `costs[r]` is what process r spent on its band `previous[r]` (seconds);
// within a band the cost is taken as uniform per row, so the split follows the measured cost
// density of the previous assignment. Every process computes the same bands from the same
// numbers; a process always keeps at least one macroblock row when there are enough.
std::vector<RowBand> plan_bands(int height, int processes, std::span<const RowBand> previous = {},
                                std::span<const double> costs = {});

}  // namespace r2m::graph

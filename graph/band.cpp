#include "graph/band.h"

#include <algorithm>
#include <numeric>

namespace r2m::graph {

std::vector<RowBand> plan_bands(int height, int processes, std::span<const RowBand> previous,
                                std::span<const double> costs) {
  const int macroblock_rows = (height + kBandRowAlignment - 1) / kBandRowAlignment;
  const int count = std::max(1, processes);
  std::vector<double> row_cost(static_cast<std::size_t>(macroblock_rows), 1.0);
  const bool measured = costs.size() == static_cast<std::size_t>(count) && previous.size() == costs.size() &&
                        std::accumulate(costs.begin(), costs.end(), 0.0) > 0.0;
  if (measured) {
    for (std::size_t r = 0; r < previous.size(); ++r) {
      const int first = previous[r].begin / kBandRowAlignment;
      const int end = std::min(macroblock_rows, (previous[r].end + kBandRowAlignment - 1) / kBandRowAlignment);
      if (end <= first) continue;
      // A floor keeps a band that measured nothing (no visible surface) from being taken as free.
      const double per_row = std::max(costs[r], 1e-9) / (end - first);
      for (int m = first; m < end; ++m) row_cost[static_cast<std::size_t>(m)] = per_row;
    }
  }
  std::vector<double> prefix(row_cost.size() + 1, 0.0);
  for (std::size_t m = 0; m < row_cost.size(); ++m) prefix[m + 1] = prefix[m] + row_cost[m];

  std::vector<RowBand> bands(static_cast<std::size_t>(count));
  int begin = 0;
  for (int r = 0; r < count; ++r) {
    int end = macroblock_rows;
    if (r + 1 < count) {
      const double target = prefix.back() * (r + 1) / count;
      end = static_cast<int>(std::lower_bound(prefix.begin(), prefix.end(), target) - prefix.begin());
      // Round to the nearer boundary, then leave each later process a row where possible.
      if (end > 0 && target - prefix[end - 1] < prefix[end] - target) --end;
      const int later = count - r - 1;
      const int lowest = std::min(begin + 1, macroblock_rows);
      end = std::clamp(end, lowest, std::max(lowest, macroblock_rows - later));
    }
    bands[r] = {std::min(height, begin * kBandRowAlignment), std::min(height, end * kBandRowAlignment)};
    begin = end;
  }
  return bands;
}

}  // namespace r2m::graph

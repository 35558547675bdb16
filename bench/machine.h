#pragma once
// The machine a benchmark's figures came from, for the line each benchmark prints first.
#include <fstream>
#include <limits>
#include <string>

namespace r2m::bench {

// The CPU model as /proc/cpuinfo names it.
inline std::string cpu_model() {
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);)
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

// The 1-minute load average, NaN where /proc/loadavg cannot be read.
inline double load_average() {
  std::ifstream in("/proc/loadavg");
  double one_minute = std::numeric_limits<double>::quiet_NaN();
  in >> one_minute;
  return one_minute;
}

}  // namespace r2m::bench

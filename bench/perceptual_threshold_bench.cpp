// Cost of the dct_threshold model (ALGORITHMS.md §5, Eq. 1-5) per 512x512 frame, against the
// issue-6 target of 2 ms (the paper spent 0.2 s), plus the mean relative threshold it yields
// per strategy and qscale on a synthetic textured frame. Plain program: prints its machine.
//
//   perceptual_threshold_bench [width height iterations]
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "nodes/masking/adaptive_quantisation.h"
#include "nodes/masking/threshold_model.h"
#include "nodes/perceptual/threshold_maps.h"
#include "nodes/masking/threshold_model.h"
#include "tests/reference_dct.h"

namespace {

using namespace r2m;

std::string cpu_model() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

// A frame with the content the masking model reacts to: smooth gradients, hard edges and
// fine texture of varying contrast, dark to bright.
std::vector<float> synthetic_luma(int width, int height) {
  std::vector<float> codes(static_cast<std::size_t>(width) * height);
  std::uint32_t state = 12345u;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      state = state * 1664525u + 1013904223u;
      const double noise = static_cast<double>(state >> 8) / 16777216.0 - 0.5;
      const double gradient = 30.0 + 180.0 * x / width;
      const double contrast = 60.0 * y / height;
      const double edge = ((x / 37 + y / 53) % 2) ? 25.0 : 0.0;
      codes[static_cast<std::size_t>(y) * width + x] =
          static_cast<float>(std::clamp(std::round(gradient + edge + contrast * noise), 16.0, 235.0));
    }
  return codes;
}

masking::LumaDct transform(const std::vector<float>& codes, int width, int height, int qscale) {
  return r2m::testing::reference_luma_dct(codes, width, height, qscale, masking::mpeg2_default_intra_matrix);
}

struct Timing {
  double median = 0.0;
  double fastest = 0.0;  // closest to the uncontended cost on a shared machine
};

template <class F>
Timing milliseconds_per_call(int iterations, F&& call) {
  call();  // warm caches and the TBB arena
  std::vector<double> times;
  for (int i = 0; i < iterations; ++i) {
    const auto begin = std::chrono::steady_clock::now();
    call();
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
  }
  std::sort(times.begin(), times.end());
  return {times[times.size() / 2], times.front()};
}

}  // namespace

int main(int argc, char** argv) {
  const int width = argc > 2 ? std::stoi(argv[1]) : 512;
  const int height = argc > 2 ? std::stoi(argv[2]) : 512;
  const int iterations = argc > 3 ? std::stoi(argv[3]) : 200;
  std::printf("machine: %s, %u hardware threads (TBB uses %d)\n", cpu_model().c_str(),
              std::thread::hardware_concurrency(), tbb::info::default_concurrency());
  std::printf("frame: %dx%d synthetic texture, %d timed iterations: median and fastest\n\n", width, height, iterations);

  const std::vector<float> codes = synthetic_luma(width, height);
  const image::ToneCurve tone;
  std::vector<float> luminance(codes.size());
  for (std::size_t p = 0; p < codes.size(); ++p) luminance[p] = tone.luma_code_to_linear(codes[p]);
  std::vector<float> tolerance(codes.size());
  std::vector<float> threshold(codes.size());
  std::vector<float> previous(codes.size());
  std::vector<std::uint8_t> valid(codes.size(), 1);

  std::printf("%-24s %6s %20s %20s %11s %11s\n", "strategy", "qscale", "ms all thr (median/min)",
              "ms 1 thr (median/min)", "dY/Y sign+", "dY/Y sign0");
  for (masking::Strategy strategy :
       {masking::Strategy::motion_compensated, masking::Strategy::quantization_dependent}) {
    masking::ThresholdParameters parameters;
    parameters.strategy = strategy;
    const masking::ThresholdModel model(parameters);
    masking::ThresholdParameters signless = parameters;
    signless.sign_of_zero = masking::SignOfZero::none;
    const masking::ThresholdModel signless_model(signless);
    for (int qscale : {2, 16, 48}) {
      const masking::LumaDct dct = transform(codes, width, height, qscale);
      signless_model.compute(dct, luminance, width, height, tolerance);
      const double signless_relative = perceptual::mean_relative_threshold(tolerance, luminance);
      const Timing all =
          milliseconds_per_call(iterations, [&] { model.compute(dct, luminance, width, height, tolerance); });
      Timing single;
      {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        single = milliseconds_per_call(iterations / 4 + 1, [&] { model.compute(dct, luminance, width, height, tolerance); });
      }
      std::printf("%-24s %6d %12.3f /%6.3f %12.3f /%6.3f %10.2f%% %10.2f%%\n",
                  strategy == masking::Strategy::motion_compensated ? "motion_compensated" : "quantization_dependent",
                  qscale, all.median, all.fastest, single.median, single.fastest,
                  100.0 * perceptual::mean_relative_threshold(tolerance, luminance), 100.0 * signless_relative);
    }
  }

  const masking::LumaDct dct = transform(codes, width, height, 16);
  const masking::ThresholdModel model{masking::ThresholdParameters{}};
  model.compute(dct, luminance, width, height, tolerance);
  std::printf("\nother per-frame operations (qscale 16, fastest of %d):\n", iterations);
  std::printf("  temporal blend (Eq. 5)           %8.3f ms\n", milliseconds_per_call(iterations, [&] {
                masking::temporal_blend(tolerance, previous, valid, 0.5f, threshold);
              }).fastest);
  std::printf("  intra_propagated carry (non-I)   %8.3f ms\n", milliseconds_per_call(iterations, [&] {
                masking::carry_threshold(previous, valid, luminance, 0.02f, 1.5f, threshold);
              }).fastest);
  std::printf("  mean relative threshold          %8.3f ms\n", milliseconds_per_call(iterations, [&] {
                volatile double m = perceptual::mean_relative_threshold(tolerance, luminance);
                (void)m;
              }).fastest);
  std::vector<std::uint8_t> rgb;
  std::printf("  false colour map                 %8.3f ms\n", milliseconds_per_call(iterations, [&] {
                rgb = perceptual::false_colour(tolerance, perceptual::ColourRange{0.0f, 0.05f});
              }).fastest);
  std::vector<float> multipliers;
  std::printf("  macroblock qscale multipliers    %8.3f ms\n", milliseconds_per_call(iterations, [&] {
                multipliers = masking::macroblock_qscale_multipliers(dct, masking::ThresholdParameters{},
                                                                        masking::AdaptiveQuantisation{});
              }).fastest);
  return 0;
}

// Speed and rate of the decoupled baseline (FfmpegEncoder: libavcodec mpeg2video on one
// thread) on the synthetic moving test pattern, per qscale and motion search. A reference
// point for mpeg_encode's benchmark on rendered sequences, not a substitute for it.
//
//   ffmpeg_encode_speed [frames=300] [size=512]
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "nodes/codec/ffmpeg/ffmpeg_encoder.h"
#include "nodes/sink/test_pattern.h"
#include "bench/machine.h"

namespace {

using r2m::bench::cpu_model;

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::stoi(argv[1]) : 300;
  const int size = argc > 2 ? std::stoi(argv[2]) : 512;
  std::printf("machine: %s, %u hardware threads\n", cpu_model().c_str(), std::thread::hardware_concurrency());
  std::printf("sequence: moving test pattern %dx%d, %d frames, 30 fps, GOP N=12 M=3, 1 thread\n", size, size, frames);

  std::vector<r2m::image::YuvFrame> source;
  source.reserve(frames);
  for (int i = 0; i < frames; ++i) source.push_back(r2m::sink::moving_test_frame(size, size, i));

  std::printf("%-6s %-7s %10s %12s %12s\n", "search", "qscale", "fps", "kbit/s", "PSNR-Y dB");
  for (auto search : {r2m::codec::MotionEstimation::epzs, r2m::codec::MotionEstimation::zero}) {
    for (int qscale : {2, 4, 8, 16, 32, 48, 62}) {
      r2m::codec::FfmpegEncoderSettings settings;
      settings.width = size;
      settings.height = size;
      settings.qscale = qscale;
      settings.motion_estimation = search;
      r2m::codec::FfmpegEncoder encoder(settings);
      std::size_t bytes = 0;
      double psnr_sum = 0.0;
      int pictures = 0;
      auto account = [&](const r2m::codec::CodedPictures& ready) {
        for (const auto& picture : ready.pictures) {
          bytes += picture.bytes.size();
          psnr_sum += picture.psnr_y;
          ++pictures;
        }
      };
      const auto start = std::chrono::steady_clock::now();
      for (int i = 0; i < frames; ++i) account(encoder.push(i, source[i]));
      account(encoder.flush());
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::printf("%-6s %-7d %10.1f %12.1f %12.2f\n", search == r2m::codec::MotionEstimation::epzs ? "epzs" : "zero",
                  qscale, frames / seconds, 8.0 * static_cast<double>(bytes) * 30.0 / frames / 1000.0,
                  psnr_sum / pictures);
    }
  }
  return 0;
}

// The mean relative threshold ΔY/Y of the dct_threshold model (ALGORITHMS.md §5) on rendered
// frames, per qscale, strategy and reading of Eq. 3, to set against the paper (Table 1, Fig. 4:
// about 6-8 % at qscale 2 and 13-15 % at 48; 9 % ... 39 % on the textured conference scene).
//
// Input: radiance PFMs that `r2m run ... --dump aux` writes (aux/NNNN_radiance.pfm). Each is
// tone-mapped as `tonemap` does (exposure 1, gamma 2.2, BT.601 luma from R'G'B', rounded),
// transformed with the MPEG DCT, intra-quantised at each qscale (round to nearest: the
// encoder's own rounding may differ slightly) and fed to the model. Luminance is Rec. 709 Y
// of the radiance, as the renderer's.
//
//   perceptual_threshold_study out/cornell-box/aux/0000_radiance.pfm [more.pfm ...]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "app/compare/image_files.h"
#include "nodes/perceptual/threshold_maps.h"
#include "nodes/masking/threshold_model.h"
#include "tests/reference_dct.h"

namespace {

using namespace r2m;

// An RGB radiance PFM as r2m run --dump aux writes it.
app::FloatImage read_radiance(const std::string& path) {
  std::optional<app::FloatImage> image = app::read_pfm(path);
  if (!image || image->channels != 3) throw std::runtime_error(path + ": not an RGB PFM");
  return std::move(*image);
}

masking::LumaDct transform(const std::vector<float>& codes, int width, int height, int qscale) {
  return r2m::testing::reference_luma_dct(codes, width, height, qscale, masking::mpeg2_default_intra_matrix);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s radiance.pfm [more.pfm ...]\n", argv[0]);
    return 2;
  }
  const image::ToneCurve tone;  // tonemap's defaults: exposure 1, gamma 2.2
  for (int a = 1; a < argc; ++a) {
    const app::FloatImage radiance = read_radiance(argv[a]);
    const int width = radiance.width;
    const int height = radiance.height;
    if (width % 8 || height % 8) throw std::runtime_error("frame is not whole 8x8 blocks");
    std::vector<float> codes(static_cast<std::size_t>(width) * height);
    std::vector<float> luminance(codes.size());
    for (std::size_t p = 0; p < codes.size(); ++p) {
      const float r = radiance.pixels[3 * p], g = radiance.pixels[3 * p + 1], b = radiance.pixels[3 * p + 2];
      luminance[p] = 0.2126f * r + 0.7152f * g + 0.0722f * b;
      const float luma = 0.299f * tone.encode(r) + 0.587f * tone.encode(g) + 0.114f * tone.encode(b);
      codes[p] = std::clamp(std::round(16.0f + 219.0f * luma), 0.0f, 255.0f);
    }
    std::printf("%s (%dx%d): mean of ΔY/Y per pixel, and in brackets ΣΔY/ΣY\n", argv[a], width, height);
    std::printf("%6s %24s %24s %24s %24s\n", "qscale", "motion_comp sign(0)=+1", "motion_comp sign(0)=0",
                "quant_dep sign(0)=+1", "quant_dep sign(0)=0");
    double luminance_sum = 0.0;
    for (float y : luminance) luminance_sum += y;
    std::vector<float> tolerance(codes.size());
    for (int qscale : {2, 4, 8, 16, 32, 48}) {
      const masking::LumaDct dct = transform(codes, width, height, qscale);
      std::printf("%6d", qscale);
      for (masking::Strategy strategy :
           {masking::Strategy::motion_compensated, masking::Strategy::quantization_dependent})
        for (masking::SignOfZero zero : {masking::SignOfZero::positive, masking::SignOfZero::none}) {
          masking::ThresholdParameters parameters;
          parameters.strategy = strategy;
          parameters.sign_of_zero = zero;
          parameters.tone = tone;
          masking::ThresholdModel(parameters).compute(dct, luminance, width, height, tolerance);
          double tolerance_sum = 0.0;
          for (float e : tolerance) tolerance_sum += e;
          std::printf(" %13.2f%% (%6.2f%%)", 100.0 * perceptual::mean_relative_threshold(tolerance, luminance),
                      100.0 * tolerance_sum / luminance_sum);
        }
      std::printf("\n");
    }
  }
  return 0;
}

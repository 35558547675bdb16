// tonemap: linear radiance -> the displayed frame (Y'CbCr 4:2:0) the encoders code.
//
// Sums the radiance inputs, applies the product's one tone curve (nodes/image/tone_curve.h:
// exposure, clip, 1/gamma) per channel and converts to studio-range BT.601 Y'CbCr with 2x2
// averaged chroma. The exposure is fixed, not adaptive: an auto-exposure would change every
// pixel whenever anything moves, which breaks both temporal coherence and the encoder's
// prediction.
//
// | parameter | type | default | range     | doc                                   |
// |-----------|------|---------|-----------|---------------------------------------|
// | exposure  | real | 1       | 1e-6..1e6 | linear scale before clipping          |
// | gamma     | real | 2.2     | 1..3      | display encoding exponent             |
//
// Inputs: direct (radiance), indirect (radiance, optional), emission (radiance, optional).
// Outputs: frame (display_frame).
// Dumps: `--dump aux` radiance and luminance PFMs; `--save-frames` frames/NNNN.png.
//
// Example:
//   frame: {type: tonemap, exposure: 1.0, gamma: 2.2}
//   edges: [direct.radiance -> frame.direct, indirect.radiance -> frame.indirect]
#include "nodes/image/tonemap.h"

#include <algorithm>
#include <cmath>

#include <oneapi/tbb/parallel_for.h>

#include "graph/node.h"
#include "nodes/image/image_payloads.h"

namespace r2m::image {
namespace {

std::uint8_t to_code(float value) { return static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L)); }

class Tonemap : public graph::Node {
 public:
  explicit Tonemap(const graph::NodeSetup& setup) {
    curve_.exposure = static_cast<float>(setup.parameters.real("exposure"));
    curve_.gamma = static_cast<float>(setup.parameters.real("gamma"));
  }

  void process(graph::Context& context) override {
    const auto direct = context.input<RadianceImage>("direct");
    const auto indirect = context.input<RadianceImage>("indirect");
    const auto emission = context.input<RadianceImage>("emission");
    const int width = direct->width;
    const int height = direct->height;
    for (const RadianceImage* other : {indirect.get(), emission.get()})
      if (other && (other->width != width || other->height != height))
        throw graph::NodeError("radiance inputs differ in size");

    auto display = std::make_shared<DisplayFrame>();
    display->frame = context.frame();
    display->yuv = YuvFrame(width, height);
    display->luminance.resize(static_cast<std::size_t>(width) * height);
    display->tone_curve = curve_;
    std::vector<glm::vec3> radiance(static_cast<std::size_t>(width) * height);
    std::vector<glm::vec3> encoded(radiance.size());  // R'G'B' in [0, 1]

    oneapi::tbb::parallel_for(0, height, [&](int y) {
      for (int x = 0; x < width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width + x;
        glm::vec3 sum = direct->pixels[i];
        if (indirect) sum += indirect->pixels[i];
        if (emission) sum += emission->pixels[i];
        radiance[i] = sum;
        display->luminance[i] = luminance(sum);
        const glm::vec3 e(curve_.encode(sum.x), curve_.encode(sum.y), curve_.encode(sum.z));
        encoded[i] = e;
        display->yuv.y[i] = to_code(16.0f + 219.0f * (0.299f * e.x + 0.587f * e.y + 0.114f * e.z));
      }
    });
    const int chroma_width = width / 2;
    oneapi::tbb::parallel_for(0, height / 2, [&](int cy) {
      for (int cx = 0; cx < chroma_width; ++cx) {
        glm::vec3 mean(0.0f);
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) mean += encoded[static_cast<std::size_t>(2 * cy + dy) * width + 2 * cx + dx];
        mean *= 0.25f;
        const std::size_t c = static_cast<std::size_t>(cy) * chroma_width + cx;
        display->yuv.cb[c] = to_code(128.0f + 224.0f * (-0.168736f * mean.x - 0.331264f * mean.y + 0.5f * mean.z));
        display->yuv.cr[c] = to_code(128.0f + 224.0f * (0.5f * mean.x - 0.418688f * mean.y - 0.081312f * mean.z));
      }
    });

    if (context.dump_wanted(graph::DumpKind::aux, "radiance")) {
      const float* channels = &radiance[0].x;
      context.dump(graph::DumpKind::aux, "radiance", width, height, 3,
                   std::vector<float>(channels, channels + 3 * radiance.size()));
    }
    if (context.dump_wanted(graph::DumpKind::aux, "luminance"))
      context.dump(graph::DumpKind::aux, "luminance", width, height, 1, display->luminance);
    if (context.dump_wanted(graph::DumpKind::frame, "frame")) {
      std::vector<std::uint8_t> rgb(radiance.size() * 3);
      for (std::size_t i = 0; i < encoded.size(); ++i)
        for (int c = 0; c < 3; ++c) rgb[3 * i + c] = to_code(255.0f * encoded[i][c]);
      context.dump(graph::DumpKind::frame, "frame", width, height, std::move(rgb));
    }
    context.output<DisplayFrame>("frame", std::move(display));
  }

 private:
  ToneCurve curve_;
};

}  // namespace

const graph::NodeDescriptor& tonemap_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "tonemap",
      .doc = "linear radiance to the displayed Y'CbCr 4:2:0 frame, with a fixed tone curve",
      .inputs = {graph::port<RadianceImage>("direct", "direct radiance (or the whole image)"),
                 graph::optional_port<RadianceImage>("indirect", "indirect radiance, added"),
                 graph::optional_port<RadianceImage>("emission", "emitted radiance seen directly, added")},
      .outputs = {graph::port<DisplayFrame>("frame", "the displayed frame with its luminance and tone curve")},
      .parameters = {{.name = "exposure", .kind = graph::ParamKind::real, .default_value = "1", .min = 1e-6,
                      .max = 1e6, .doc = "linear scale before clipping"},
                     {.name = "gamma", .kind = graph::ParamKind::real, .default_value = "2.2", .min = 1, .max = 3,
                      .doc = "display encoding exponent"}},
      .dumps = {{"radiance", graph::DumpKind::aux, "the summed linear radiance"},
                {"luminance", graph::DumpKind::aux, "its linear luminance"},
                {"frame", graph::DumpKind::frame, "the displayed frame"}},
      .create = &graph::create_node<Tonemap>};
  return descriptor;
}

}  // namespace r2m::image

// mux: coded MPEG pictures -> a video file through libavformat. The container follows the
// file extension (.m2v/.m1v elementary stream, .mpg program stream, .ts, .mp4, .mkv) unless
// `format` names a libavformat muxer. Each picture is written and flushed when it arrives,
// so a run that stops early leaves a file that decodes up to its last picture (MP4 up to its
// last complete fragment, one per GOP); close() writes the trailer.
//
// | parameter      | type    | default   | range | doc                                                  |
// |----------------|---------|-----------|-------|------------------------------------------------------|
// | path           | string  | video.mpg |       | output file; relative paths go into the run's --out  |
// | format         | string  | ""        |       | libavformat muxer name; empty: from the extension    |
// | low_latency    | boolean | false     |       | MPEG-TS for live use: no mux delay, PCR every frame  |
// | fragmented_mp4 | boolean | true      |       | MP4 as fragments (valid if cut short) vs one moov    |
//
// Inputs: stream (coded_pictures). Outputs: none (a sink).
// Counters: pictures (written this frame).
//
// Example:
//   out: {type: mux, path: video.mpg}
//   edges: [encode.stream -> out]
#include "nodes/sink/mux.h"

#include <filesystem>
#include <memory>

#include "graph/node.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/sink/muxer.h"

namespace r2m::sink {
namespace {

MuxerSettings settings_from(const graph::NodeSetup& setup) {
  MuxerSettings settings;
  std::filesystem::path path = setup.parameters.string("path");
  if (path.is_relative() && setup.files != nullptr) path = setup.files->directory() / path;
  settings.path = path.string();
  settings.format = setup.parameters.string("format");
  settings.low_latency = setup.parameters.boolean("low_latency");
  settings.fragmented_mp4 = setup.parameters.boolean("fragmented_mp4");
  return settings;
}

void check_settings(const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
  const MuxerSettings settings = settings_from(setup);
  if (setup.parameters.string("path").empty()) {
    problems.push_back({"path", "path must name the output file"});
    return;
  }
  // The container choice does not depend on the standard except for the elementary stream
  // and program stream flavours, which exist for both.
  try {
    muxer_format_for(settings, codec::VideoStandard::mpeg2);
  } catch (const MuxError& error) {
    problems.push_back({settings.format.empty() ? "path" : "format", error.what()});
  }
}

class Mux : public graph::Node {
 public:
  explicit Mux(const graph::NodeSetup& setup) : settings_(settings_from(setup)) {}

  void process(graph::Context& context) override {
    const auto stream = context.input<codec::CodedPictures>("stream");
    // The file opens with the first message: the stream's size and rate come with it.
    if (!muxer_) muxer_ = std::make_unique<Muxer>(settings_, stream->info);
    muxer_->write(*stream);
    context.counter("pictures", static_cast<double>(stream->pictures.size()));
  }

  void close() override {
    if (muxer_) muxer_->close();
  }

 private:
  MuxerSettings settings_;
  std::unique_ptr<Muxer> muxer_;
};

}  // namespace

const graph::NodeDescriptor& mux_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "mux",
      .doc = "coded pictures into a video file (.m2v .mpg .ts .mp4 .mkv) through libavformat",
      .inputs = {graph::port<codec::CodedPictures>("stream", "coded pictures in decode order")},
      .outputs = {},
      .parameters = {{.name = "path", .kind = graph::ParamKind::string, .default_value = "video.mpg",
                      .doc = "output file; a relative path is put into the run's output directory"},
                     {.name = "format", .kind = graph::ParamKind::string, .default_value = "\"\"",
                      .doc = "libavformat muxer name (mpegts, vob, mp4, ...); empty: chosen from the extension"},
                     {.name = "low_latency", .kind = graph::ParamKind::boolean, .default_value = "false",
                      .doc = "MPEG-TS for live streaming: no mux delay, a PCR with every frame"},
                     {.name = "fragmented_mp4", .kind = graph::ParamKind::boolean, .default_value = "true",
                      .doc = "MP4 as one fragment per GOP, valid even if the run stops early"}},
      .side_effect = true,
      .stateful = true,
      .create = &graph::create_node<Mux>,
      .check = &check_settings};
  return descriptor;
}

}  // namespace r2m::sink

// Our MPEG-2 encoder (r2m_codec, the renderer's exact motion, no search) against libavcodec's
// mpeg2video (EPZS search, and -motion_est zero) on rendered sequences: the Cornell box and
// Sponza (or Sibenik) camera paths, frames per second on one thread and BD-rate (bitrate at
// equal luma PSNR) over quantiser_scale_code 2..31 (quantiser_scale 4..62), the same GOP
// (N=12, M=3, open), B-pictures and qscale for both (the encoder's acceptance figures).
//
//   codec_rendered_bench [frames=300] [size=512] [cache=/tmp/r2m-codec-bench] [scenes=cornell-box,sponza] [ours|types|rate|hash]
//
// "ours" runs only r2m_codec at qscale 8 and 32, best of three (for profiling); "types" prints
// both encoders' bits and PSNR per picture type at qscale 4, 16 and 46; "rate" only the
// curves, speed ratio and BD-rate of r2m_codec without luma DCT output against FFmpeg's EPZS;
// "hash" a hash of r2m_codec's streams and published luma DCTs at qscale 4, 16 and 62, which a
// speed-up claimed bit-exact must leave unchanged (and the stream and c when publishing c alone,
// which must match). The full run times r2m_codec three ways: publishing c and c~ (what
// quantization_dependent masking reads), c only (the other strategies), and nothing.
//
// The sequences are rendered once through the project's own nodes and executor (scene_source,
// accel_update, eye_rays, direct_light, tonemap; all threads) and cached under `cache`: the
// tone-mapped Y'CbCr frames and every motion field the encoder's GOP asks eye_rays for (P:
// toward the previous anchor; B: toward both), recorded by running our encoder on the live
// motion. Rendering is cheap on purpose: direct light only (no indirect, no VPLs), and the
// scenes' 2 s animations spread over the frame count (300 frames: 150 frames per scene second),
// so the motion per frame is a fifth of the 60-frame pipelines'. Coded as 30 fps streams.
//
// Times are thread CPU time (the machine is shared); our encoder's time excludes reading the
// cached motion fields back (the renderer's work in the coupled pipeline).
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <tbb/global_control.h>

#include "bench/bench_files.h"
#include "bench/codec_bench_support.h"
#include "graph/executor.h"
#include "graph/node.h"
#include "graph/pipeline.h"
#include "nodes/all_nodes.h"
#include "nodes/camera/eye_rays.h"
#include "nodes/image/image_payloads.h"

using namespace r2m;
using namespace r2m::codec::bench;
namespace fs = std::filesystem;

using r2m::bench::asset_present;
using r2m::bench::source_dir;

namespace {

fs::path field_path(const fs::path& directory, int frame, int reference) {
  return directory / "motion" / (std::to_string(frame) + "_" + std::to_string(reference) + ".field");
}

void write_field(const fs::path& path, const camera::MotionField& field) {
  std::ofstream out(path, std::ios::binary);
  const int size[2] = {field.width, field.height};
  out.write(reinterpret_cast<const char*>(size), sizeof size);
  out.write(reinterpret_cast<const char*>(field.dx.data()), static_cast<std::streamsize>(field.dx.size() * sizeof(float)));
  out.write(reinterpret_cast<const char*>(field.dy.data()), static_cast<std::streamsize>(field.dy.size() * sizeof(float)));
  out.write(reinterpret_cast<const char*>(field.valid.data()), static_cast<std::streamsize>(field.valid.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

// Passes eye_rays' answers through and keeps a copy of each on disk.
class RecordingMotion : public camera::MotionSource {
 public:
  RecordingMotion(std::shared_ptr<const camera::MotionSource> inner, fs::path directory)
      : inner_(std::move(inner)), directory_(std::move(directory)) {}
  int frame() const override { return inner_->frame(); }
  const std::vector<float>& view_depth() const override { return inner_->view_depth(); }
  camera::MotionField toward(int reference, const camera::MotionSource* source) const override {
    const auto* recording = dynamic_cast<const RecordingMotion*>(source);
    camera::MotionField field = inner_->toward(reference, recording ? recording->inner_.get() : source);
    write_field(field_path(directory_, inner_->frame(), reference), field);
    return field;
  }

 private:
  std::shared_ptr<const camera::MotionSource> inner_;
  fs::path directory_;
};

// Answers from the cache what RecordingMotion stored.
class CachedMotion : public camera::MotionSource {
 public:
  CachedMotion(fs::path directory, int frame) : directory_(std::move(directory)), frame_(frame) {}
  int frame() const override { return frame_; }
  const std::vector<float>& view_depth() const override { return no_depth_; }
  camera::MotionField toward(int reference, const camera::MotionSource*) const override {
    const fs::path path = field_path(directory_, frame_, reference);
    std::ifstream in(path, std::ios::binary);
    int size[2] = {0, 0};
    in.read(reinterpret_cast<char*>(size), sizeof size);
    if (!in) throw std::runtime_error("no cached field " + path.string() + " (cache from another GOP?)");
    camera::MotionField field(size[0], size[1]);
    field.frame = frame_;
    field.reference_frame = reference;
    in.read(reinterpret_cast<char*>(field.dx.data()), static_cast<std::streamsize>(field.dx.size() * sizeof(float)));
    in.read(reinterpret_cast<char*>(field.dy.data()), static_cast<std::streamsize>(field.dy.size() * sizeof(float)));
    in.read(reinterpret_cast<char*>(field.valid.data()), static_cast<std::streamsize>(field.valid.size()));
    if (!in) throw std::runtime_error("truncated cached field " + path.string());
    return field;
  }

 private:
  fs::path directory_;
  int frame_;
  std::vector<float> no_depth_;
};

codec::EncoderSettings recording_settings(int width, int height) {
  codec::EncoderSettings settings;
  settings.width = width;
  settings.height = height;
  settings.gop_size = 12;  // as run_ours: the fields a GOP asks for depend on N and M only
  settings.anchor_distance = 3;
  settings.publish_luma_dct = false;
  return settings;
}

// The bench's sink: appends each tone-mapped frame to frames.yuv and codes it with our encoder
// through RecordingMotion, so that exactly the fields the GOP needs land in the cache.
class CaptureNode : public graph::Node {
 public:
  explicit CaptureNode(const graph::NodeSetup& setup)
      : directory_(setup.parameters.string("directory")),
        encoder_(recording_settings(setup.pipeline->width, setup.pipeline->height)),
        frames_(directory_ / "frames.yuv", std::ios::binary | std::ios::trunc) {}

  void process(graph::Context& context) override {
    const auto frame = context.input<image::DisplayFrame>("frame");
    const auto motion = context.input<camera::MotionSource>("motion");
    const image::YuvFrame& yuv = frame->yuv;
    for (const auto* plane : {&yuv.y, &yuv.cb, &yuv.cr})
      frames_.write(reinterpret_cast<const char*>(plane->data()), static_cast<std::streamsize>(plane->size()));
    encoder_.push(context.frame(), std::shared_ptr<const image::YuvFrame>(frame, &frame->yuv),
                  std::make_shared<RecordingMotion>(motion, directory_));
    if (context.is_last_frame()) {
      encoder_.flush();
      frames_.close();
      std::ofstream(directory_ / "complete") << context.frame() + 1 << "\n";
    }
  }

 private:
  fs::path directory_;
  codec::MpegEncoder encoder_;
  std::ofstream frames_;
};

const graph::NodeDescriptor& capture_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "codec_bench_capture",
      .doc = "codec_rendered_bench's sink: frames and the GOP's motion fields to a cache folder",
      .inputs = {graph::port<image::DisplayFrame>("frame", "the displayed frame"),
                 graph::port<camera::MotionSource>("motion", "the renderer's exact motion of this frame")},
      .outputs = {},
      .parameters = {{.name = "directory", .kind = graph::ParamKind::string, .default_value = "\"\"",
                      .doc = "cache folder (holds motion/)"}},
      .side_effect = true,
      .stateful = true,
      .create = &graph::create_node<CaptureNode>};
  return descriptor;
}

struct SceneSpec {
  std::string name;
  std::string scene_file;  // relative to pipelines/
  std::string direct;      // direct_light parameters
};

std::string pipeline_text(const SceneSpec& scene, int frames, int size, const fs::path& directory) {
  // The scenes animate over 2 s of scene time; the frames spread over all of it.
  const double fps = frames / 2.0;
  std::ostringstream text;
  text << "pipeline: codec-bench-" << scene.name << "\n"
       << "scene: " << scene.scene_file << "\n"
       << "frames: " << frames << "\nfps: " << fps << "\nresolution: [" << size << ", " << size << "]\n"
       << "max_frames_in_flight: 2\n"
       << "nodes:\n"
       << "  scene:   {type: scene_source}\n"
       << "  accel:   {type: accel_update, update: refit}\n"
       << "  eye:     {type: eye_rays, mode: packet}\n"
       << "  direct:  {type: direct_light" << scene.direct << "}\n"
       << "  frame:   {type: tonemap, exposure: 1.0, gamma: 2.2}\n"
       << "  capture: {type: codec_bench_capture, directory: \"" << directory.string() << "\"}\n"
       << "edges:\n"
       << "  - scene -> accel\n  - accel -> eye, direct\n  - scene -> eye\n  - eye.gbuffer -> direct\n"
       << "  - direct -> frame.direct\n  - frame -> capture.frame\n  - eye.motion -> capture.motion\n";
  return text.str();
}

void render(const SceneSpec& scene, int frames, int size, const fs::path& directory) {
  fs::remove_all(directory);
  fs::create_directories(directory / "motion");
  graph::Registry registry;
  nodes::register_all(registry);
  registry.add(capture_descriptor());
  graph::PipelineLoader loader(registry);
  graph::Diagnostics diagnostics;
  graph::Pipeline pipeline = loader.parse_text(pipeline_text(scene, frames, size, directory),
                                               (source_dir() / "pipelines" / "codec-bench.yaml").string(), diagnostics);
  loader.create(pipeline, diagnostics);
  loader.apply_parameters(pipeline, {}, diagnostics);
  loader.link(pipeline, diagnostics);
  loader.validate(pipeline, diagnostics);
  if (diagnostics.empty()) loader.instantiate(pipeline, nullptr, diagnostics);
  if (!diagnostics.empty()) throw graph::PipelineError(std::move(diagnostics));
  const auto start = std::chrono::steady_clock::now();
  graph::RunOptions options;
  options.on_frame_done = [](int done, int total) {
    if (done % 50 == 0 || done == total) std::fprintf(stderr, "  rendered %d/%d\n", done, total);
  };
  const graph::RunResult result = graph::run_pipeline(pipeline, options);
  if (result.failure) throw std::runtime_error(result.failure->format());
  std::printf("rendered %s: %d frames in %.0f s (all threads)\n", scene.name.c_str(), result.frames_completed,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
}

Frames load_frames(const fs::path& directory, int count, int size) {
  std::ifstream in(directory / "frames.yuv", std::ios::binary);
  Frames frames;
  for (int i = 0; i < count; ++i) {
    auto frame = std::make_shared<image::YuvFrame>(size, size);
    for (auto* plane : {&frame->y, &frame->cb, &frame->cr})
      in.read(reinterpret_cast<char*>(plane->data()), static_cast<std::streamsize>(plane->size()));
    if (!in) throw std::runtime_error("frames.yuv in " + directory.string() + " is short");
    frames.push_back(std::move(frame));
  }
  return frames;
}

// FNV-1a over the coded bytes and the published coefficients, in coded order.
struct StreamHash {
  std::uint64_t value = 1469598103934665603ull;
  void add(const void* data, std::size_t size) {
    const auto* bytes = static_cast<const std::uint8_t*>(data);
    for (std::size_t i = 0; i < size; ++i) value = (value ^ bytes[i]) * 1099511628211ull;
  }
};

struct StreamHashes {
  StreamHash stream, dct;
};

// The stream and the published coefficients (c, then c~ where published) frame by frame.
StreamHashes hash_encoding(const codec::EncoderSettings& settings, const Frames& frames, const MotionOf& motion_of) {
  codec::MpegEncoder encoder(settings);
  StreamHashes hashes;
  auto take = [&](const codec::PushResult& result) {
    for (const auto& picture : result.pictures) hashes.stream.add(picture.bytes.data(), picture.bytes.size());
    hashes.stream.add(result.end_of_sequence.data(), result.end_of_sequence.size());
    if (result.luma_dct) {
      hashes.dct.add(result.luma_dct->original.data(), result.luma_dct->original.size() * sizeof(float));
      hashes.dct.add(result.luma_dct->dequantized.data(), result.luma_dct->dequantized.size() * sizeof(float));
    }
  };
  for (std::size_t i = 0; i < frames.size(); ++i)
    take(encoder.push(static_cast<int>(i), frames[i], motion_of(static_cast<int>(i))));
  take(encoder.flush());
  return hashes;
}

void print_stream_hashes(const Frames& frames, const MotionOf& motion_of) {
  for (int qscale : {4, 16, 62}) {
    codec::EncoderSettings settings = recording_settings(frames[0]->width, frames[0]->height);
    settings.qscale = qscale;
    settings.publish_luma_dct = true;
    const StreamHashes both = hash_encoding(settings, frames, motion_of);
    // Publishing c alone must code the same stream and the same c.
    settings.publish_dequantised = false;
    const StreamHashes original_only = hash_encoding(settings, frames, motion_of);
    std::printf("  qscale %2d: stream %016llx, luma DCT %016llx; publishing c only: stream %016llx, c %016llx\n",
                qscale, static_cast<unsigned long long>(both.stream.value),
                static_cast<unsigned long long>(both.dct.value),
                static_cast<unsigned long long>(original_only.stream.value),
                static_cast<unsigned long long>(original_only.dct.value));
  }
}

}  // namespace

int main(int argc, char** argv) {
  const int frame_count = argc > 1 ? std::atoi(argv[1]) : 300;
  const int size = argc > 2 ? std::atoi(argv[2]) : 512;
  const fs::path cache = argc > 3 ? fs::path(argv[3]) : fs::path("/tmp/r2m-codec-bench");
  const std::string wanted = argc > 4 ? argv[4] : "cornell-box,sponza";
  const bool only_ours = argc > 5 && std::string(argv[5]) == "ours";
  const bool only_types = argc > 5 && std::string(argv[5]) == "types";
  const bool only_rate = argc > 5 && std::string(argv[5]) == "rate";
  const bool only_hash = argc > 5 && std::string(argv[5]) == "hash";
  const char* assets = std::getenv("R2M_ASSETS");
  if ((assets == nullptr || *assets == '\0') && fs::exists(source_dir().parent_path() / "shared" / "scenes"))
    setenv("R2M_ASSETS", (source_dir().parent_path() / "shared" / "scenes").c_str(), 1);
  keep_heap_untrimmed();

  const std::vector<SceneSpec> scenes = {
      {"cornell-box", "../scenes/cornell-box.yaml", ", area_samples: 16"},
      {"sponza", "../scenes/sponza.yaml", ""},
      {"sibenik", "../scenes/sibenik.yaml", ""},
  };
  std::printf("CPU: %s, %u hardware threads; encoders on one thread (thread CPU time)\n", cpu_model().c_str(),
              std::thread::hardware_concurrency());
  std::printf("rendered sequences %dx%d, %d frames, coded as 30 fps, N=12 M=3 open GOP, constant qscale\n",
              size, size, frame_count);
  std::printf("rendering: direct light only (no indirect light, no VPLs), the scenes' 2 s paths over %d frames\n",
              frame_count);
  std::printf("ffmpeg mpeg2video at libavcodec's defaults: %s\n\n", ffmpeg_decision_options().c_str());
  // quantiser_scale_code 2..31 (FFmpeg's -qscale range above the lossless-ish code 1).
  const std::vector<int> qscales = {4, 6, 8, 12, 16, 24, 32, 46, 62};

  for (const SceneSpec& scene : scenes) {
    if (wanted.find(scene.name) == std::string::npos) continue;
    if (scene.name != "cornell-box" && !asset_present(scene.name)) {
      std::printf("%s: skipped, not in R2M_ASSETS\n", scene.name.c_str());
      continue;
    }
    const fs::path directory = cache / (scene.name + "-" + std::to_string(size) + "-" + std::to_string(frame_count));
    if (!fs::exists(directory / "complete")) render(scene, frame_count, size, directory);
    Frames frames = load_frames(directory, frame_count, size);
    const MotionOf motion_of = [&](int frame) { return std::make_shared<CachedMotion>(directory, frame); };

    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    if (only_hash) {
      std::printf("== %s ==\n", scene.name.c_str());
      print_stream_hashes(frames, motion_of);
      continue;
    }
    // Warm-up: first-touch page faults would otherwise count against the first run.
    const Frames head(frames.begin(), frames.begin() + std::min(frame_count, 13));
    run_ours(head, motion_of, 8, 5, true);
    run_ffmpeg(head, 8, false);
    if (only_types) {
      std::printf("== %s ==\n", scene.name.c_str());
      for (int q : {4, 16, 46}) {
        print_picture_types("r2m_codec, no luma DCT out", run_ours(frames, motion_of, q, 5, true, false));
        print_picture_types("ffmpeg mpeg2video (epzs)", run_ffmpeg(frames, q, false));
      }
      continue;
    }
    if (only_rate) {
      std::vector<RatePoint> ours_bare, ffmpeg_epzs;
      for (int q : qscales) {
        ours_bare.push_back(run_ours(frames, motion_of, q, 5, true, false));
        ffmpeg_epzs.push_back(run_ffmpeg(frames, q, false));
      }
      std::printf("== %s ==\n", scene.name.c_str());
      print_curve("r2m_codec, no luma DCT out", ours_bare);
      print_curve("ffmpeg mpeg2video (epzs)", ffmpeg_epzs);
      std::printf("%s fps ratio r2m (no luma DCT out)/epzs %.2f, BD-rate vs epzs %+.1f %%\n\n", scene.name.c_str(),
                  mean_fps(ours_bare) / mean_fps(ffmpeg_epzs), bd_rate(ffmpeg_epzs, ours_bare));
      continue;
    }
    if (only_ours) {
      std::printf("== %s ==\n", scene.name.c_str());
      for (int q : {8, 32}) {
        RatePoint best = run_ours(frames, motion_of, q, 5, true);
        for (int repeat = 0; repeat < 2; ++repeat) {
          const RatePoint again = run_ours(frames, motion_of, q, 5, true);
          if (again.fps > best.fps) best = again;
        }
        print_curve("r2m_codec, best of 3", {best});
      }
      continue;
    }

    std::vector<RatePoint> ours, ours_original, ours_bare, ffmpeg_epzs, ffmpeg_zero;
    for (int q : qscales) {
      ours.push_back(run_ours(frames, motion_of, q, 5, true));
      ours_original.push_back(run_ours(frames, motion_of, q, 5, true, true, false));
      ours_bare.push_back(run_ours(frames, motion_of, q, 5, true, false));
      ffmpeg_epzs.push_back(run_ffmpeg(frames, q, false));
      ffmpeg_zero.push_back(run_ffmpeg(frames, q, true));
    }
    std::printf("== %s ==\n", scene.name.c_str());
    print_curve("r2m_codec (5 cand, +-1/2)", ours);
    print_curve("r2m_codec, luma DCT c only", ours_original);
    print_curve("r2m_codec, no luma DCT out", ours_bare);
    print_curve("ffmpeg mpeg2video (epzs)", ffmpeg_epzs);
    print_curve("ffmpeg -motion_est zero", ffmpeg_zero);
    std::printf("%s mean fps: r2m_codec %.1f publishing c and c~ (%.1f c only, %.1f publishing nothing); ffmpeg epzs "
                "%.1f, zero %.1f; ratio r2m/epzs %.2f (%.2f c only, %.2f nothing)\n",
                scene.name.c_str(), mean_fps(ours), mean_fps(ours_original), mean_fps(ours_bare),
                mean_fps(ffmpeg_epzs), mean_fps(ffmpeg_zero), mean_fps(ours) / mean_fps(ffmpeg_epzs),
                mean_fps(ours_original) / mean_fps(ffmpeg_epzs), mean_fps(ours_bare) / mean_fps(ffmpeg_epzs));
    std::printf("%s BD-rate of r2m_codec vs ffmpeg epzs: %+.1f %% (negative = fewer bits at equal PSNR)\n",
                scene.name.c_str(), bd_rate(ffmpeg_epzs, ours));
    std::printf("%s BD-rate of r2m_codec vs ffmpeg zero motion: %+.1f %%\n\n", scene.name.c_str(),
                bd_rate(ffmpeg_zero, ours));
  }
  return 0;
}

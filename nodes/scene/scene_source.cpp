// scene_source: the pipeline clock -> the scene's state at each frame.
//
// Loads the pipeline's `scene:` file once (paths resolve beside it, then through R2M_ASSETS)
// and evaluates its animation at time = time_offset + frame / fps. The output's version is the
// state's content hash, so a frame whose objects, lights and camera are where they were in the
// frame before lets everything downstream be skipped as cached.
//
// | parameter        | type    | default | range       | doc                                                 |
// |------------------|---------|---------|-------------|-----------------------------------------------------|
// | time_offset      | real    | 0       | -1e6..1e6   | scene time of frame 0, seconds                      |
// | missing_textures | choice  | error   | error, magenta | a texture file that cannot be read: fail, or magenta with a warning |
//
// Scenes are shared: every scene_source of the process that loads the same file with the same
// options gets the same immutable Scene (a cache of weak references keyed by canonical path and
// texture policy), so the sessions of a streaming server hold one copy; it is freed with the
// last user.
//
// Camera-steerable: when the run provides a CameraFeed service (camera_feed.h; r2m serve does,
// per session), it steers the camera instead of the scene's path. Each frame's camera is then
// fixed when the frame starts (CameraFeed::fix), put into the state (its camera_version and
// version re-hashed), and the feed travels with the snapshot so that motion toward other
// frames uses their recorded cameras.
//
// Outputs: scene (scene). Counters: triangles.
//
// Example:
//   scene: {type: scene_source}
//   edges: [scene -> accel]
#include "nodes/scene/scene_source.h"

#include <map>
#include <mutex>

#include "graph/node.h"

namespace r2m::scene {
std::shared_ptr<const Scene> shared_scene(const std::filesystem::path& file, const LoadOptions& options) {
  static std::mutex mutex;
  static std::map<std::pair<std::string, int>, std::weak_ptr<const Scene>> cache;
  std::error_code error;
  std::filesystem::path canonical = std::filesystem::weakly_canonical(file, error);
  if (error) canonical = file;
  const auto key = std::make_pair(canonical.string(), static_cast<int>(options.missing_textures));
  // Loading under the lock: two sessions opening at once then load once, not twice.
  std::lock_guard lock(mutex);
  if (auto existing = cache[key].lock()) return existing;
  for (auto it = cache.begin(); it != cache.end();) it = it->second.expired() ? cache.erase(it) : std::next(it);
  auto scene = load_scene(file, options);
  cache[key] = scene;
  return scene;
}

namespace {

std::uint64_t combine_versions(std::uint64_t geometry, std::uint64_t lights, std::uint64_t camera) {
  std::uint64_t value = 0xcbf29ce484222325ull;
  for (std::uint64_t part : {geometry, lights, camera})
    for (int byte = 0; byte < 8; ++byte) {
      value ^= (part >> (8 * byte)) & 0xffu;
      value *= 0x100000001b3ull;
    }
  return value;
}

// The scene a node with these parameters loads: what the node and `r2m validate` both read.
std::shared_ptr<const Scene> scene_of(const graph::NodeSetup& setup) {
  if (setup.pipeline->scene_file.empty())
    throw graph::NodeError("the pipeline names no scene file (top-level key 'scene')");
  LoadOptions options;
  options.missing_textures = setup.parameters.string("missing_textures") == "magenta" ? MissingTexturePolicy::magenta
                                                                                       : MissingTexturePolicy::error;
  return shared_scene(setup.pipeline->scene_file, options);
}

class SceneSource : public graph::Node {
 public:
  explicit SceneSource(const graph::NodeSetup& setup)
      : time_offset_(setup.parameters.real("time_offset")), fps_(setup.pipeline->fps) {
    scene_ = scene_of(setup);
    feed_ = setup.service<CameraFeed>();
  }

  void process(graph::Context& context) override {
    auto snapshot = std::make_shared<SceneSnapshot>();
    snapshot->frame = context.frame();
    snapshot->time_offset = time_offset_;
    snapshot->scene = scene_;
    snapshot->state = scene_->state_at(time_offset_ + context.frame() / fps_);
    if (feed_) {
      SceneState& state = snapshot->state;
      state.camera = feed_->fix(context.frame());
      state.camera_version = CameraFeed::content_hash(state.camera);
      state.version = combine_versions(state.geometry_version, state.lights_version, state.camera_version);
      snapshot->camera_feed = feed_;
    }
    const std::uint64_t version = snapshot->state.version;
    context.counter("triangles", static_cast<double>(scene_->triangle_count()));
    context.output<SceneSnapshot>("scene", std::move(snapshot), version);
  }

 private:
  double time_offset_;
  double fps_;
  std::shared_ptr<const Scene> scene_;
  std::shared_ptr<CameraFeed> feed_;
};

}  // namespace

const graph::NodeDescriptor& scene_source_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "scene_source",
      .doc = "loads the pipeline's scene and evaluates its animation at each frame",
      .outputs = {graph::port<SceneSnapshot>("scene", "the scene and its state at this frame")},
      .parameters = {{.name = "time_offset", .kind = graph::ParamKind::real, .default_value = "0", .min = -1e6,
                      .max = 1e6, .doc = "scene time of frame 0, seconds"},
                     {.name = "missing_textures", .kind = graph::ParamKind::choice, .default_value = "error",
                      .choices = {"error", "magenta"},
                      .doc = "a texture file that cannot be read: fail, or magenta with a warning"}},
      .roles = {graph::Role::camera_steerable},
      .create = &graph::create_node<SceneSource>,
      .check_inputs =
          [](const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
            try {
              scene_of(setup);
            } catch (const std::exception& e) {
              problems.push_back({"", e.what()});
            }
          }};
  return descriptor;
}

}  // namespace r2m::scene

// accel_update: the scene's state -> its Embree acceleration structure at that state.
//
// The static geometry is built once at high quality when the node starts on the first
// frame; dynamic objects are instances whose transforms are updated every frame by refitting
// or rebuilding the top level, and deforming ones (skins, morph targets) have their own bottom
// level refitted or rebuilt to each pose (see accel.h). The output's version follows the geometry and
// the lights only, not the camera: a camera walkthrough of a static scene leaves photon
// tracing and the light tree cached.
//
// | parameter | type   | default | range          | doc                                          |
// |-----------|--------|---------|----------------|----------------------------------------------|
// | update    | choice | refit   | refit, rebuild | how dynamic instances update per frame       |
//
// Inputs: scene (scene). Outputs: accel (accel). Counters: static_build_ms, top_levels.
//
// Example:
//   accel: {type: accel_update, update: refit}
//   edges: [scene -> accel, accel -> eye]
#include "nodes/accel/accel_update.h"

#include "graph/node.h"
#include "nodes/scene/scene_payloads.h"

namespace r2m::accel {
namespace {

class AccelUpdate : public graph::Node {
 public:
  explicit AccelUpdate(const graph::NodeSetup& setup) {
    options_.update = setup.parameters.string("update") == "rebuild" ? UpdateMode::rebuild : UpdateMode::refit;
  }

  void process(graph::Context& context) override {
    const auto snapshot = context.input<scene::SceneSnapshot>("scene");
    if (!scene_accel_ || snapshot->scene != scene_) {
      scene_ = snapshot->scene;
      scene_accel_ = std::make_unique<SceneAccel>(scene_, options_);
      context.counter("static_build_ms", scene_accel_->static_build_ms());
    }
    std::shared_ptr<const AccelState> state = scene_accel_->update(snapshot->state);
    context.counter("top_levels", static_cast<double>(scene_accel_->top_level_count()));
    // Geometry and lights decide what a ray hits and what light photons carry; the camera,
    // also in the state, does not.
    const std::uint64_t key = snapshot->state.geometry_version * 0x9e3779b97f4a7c15ULL ^ snapshot->state.lights_version;
    context.output<AccelState>("accel", std::move(state), key);
  }

 private:
  AccelOptions options_;
  std::shared_ptr<const scene::Scene> scene_;
  std::unique_ptr<SceneAccel> scene_accel_;
};

}  // namespace

const graph::NodeDescriptor& accel_update_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "accel_update",
      .doc = "Embree BVH of the scene: static geometry built once, dynamic instances updated per frame",
      .inputs = {graph::port<scene::SceneSnapshot>("scene", "the scene at this frame")},
      .outputs = {graph::port<AccelState>("accel", "the acceleration structure at this frame")},
      .parameters = {{.name = "update", .kind = graph::ParamKind::choice, .default_value = "refit",
                      .choices = {"refit", "rebuild"}, .doc = "how dynamic instances update per frame"}},
      .create = &graph::create_node<AccelUpdate>};
  return descriptor;
}

}  // namespace r2m::accel

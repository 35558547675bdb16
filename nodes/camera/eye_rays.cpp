// eye_rays: the acceleration structure and the camera -> the G-buffer and exact motion.
//
// One task per 16x16 macroblock, rays traced as Embree packets (16-wide where the CPU runs
// them natively, else 8 or 4), as streams, or one at a time for comparison; all modes give
// bit-identical G-buffers (see eye_ray_tracing.h). The `motion` output answers the encoder's
// requests for motion toward any other frame exactly, from this frame's G-buffer and the
// cameras and transforms of both frames, computed when asked and only for the pixels asked
// for (the encoder asks for every eighth row; a whole field for nodes that want one). Under
// mpirun it renders by band: the rows of
// Context::band() (README "Distributed runs").
//
// | parameter       | type    | default | range                 | doc                                            |
// |-----------------|---------|---------|-----------------------|------------------------------------------------|
// | mode            | choice  | packet  | packet, stream, single | how eye rays are traced                       |
// | packet_width    | integer | 0       | 0..16                 | 16, 8 or 4; 0 the widest this CPU runs natively |
// | depth_tolerance | real    | 0.02    | 0..1                  | relative depth difference that still counts as the same surface in another frame |
// | specular_bounces | integer | 8      | 0..64                 | mirror and glass events an eye path follows before the diffuse shading |
//
// Mirrors and glass: a pixel whose surface has an ideal specular lobe follows its eye path
// (specular_chain.h) to the first surface the diffuse shading takes, and the G-buffer holds that
// surface with the path's throughput in its albedo and emission; its motion is that of the
// mirror image point, carried by the mirror (gbuffer.h says why).
//
// Inputs: accel (accel), scene (scene). Outputs: gbuffer (gbuffer), motion (motion).
// Counters: rays, hits, packet_width, specular_pixels. Dumps (`--dump aux`): depth, normal, motion (toward t-1).
//
// Example:
//   eye: {type: eye_rays, mode: packet}
//   edges: [accel -> eye, scene -> eye, eye.gbuffer -> direct, eye.motion -> encode.motion]
#include "nodes/camera/eye_rays.h"

#include <cmath>

#include "graph/node.h"
#include "nodes/accel/accel_payloads.h"
#include "nodes/camera/eye_ray_tracing.h"
#include "nodes/camera/gbuffer_motion.h"
#include "nodes/scene/scene_payloads.h"

namespace r2m::camera {
namespace {

class EyeRays : public graph::Node {
 public:
  explicit EyeRays(const graph::NodeSetup& setup)
      : fps_(setup.pipeline->fps), depth_tolerance_(static_cast<float>(setup.parameters.real("depth_tolerance"))) {
    options_.width = setup.pipeline->width;
    options_.height = setup.pipeline->height;
    const std::string& mode = setup.parameters.string("mode");
    options_.mode = mode == "stream" ? TraceMode::stream : mode == "single" ? TraceMode::single : TraceMode::packet;
    options_.packet_width = static_cast<int>(setup.parameters.integer("packet_width"));
    options_.specular_bounces = static_cast<int>(setup.parameters.integer("specular_bounces"));
  }

  void process(graph::Context& context) override {
    const auto accel = context.input<accel::AccelState>("accel");
    const auto snapshot = context.input<scene::SceneSnapshot>("scene");
    auto gbuffer = std::make_shared<GBuffer>();
    EyeRayOptions options = options_;
    options.rows = context.band();
    const EyeRayStatistics statistics = trace_eye_rays(*accel, snapshot->state, options, context.frame(), *gbuffer);
    gbuffer->camera_feed = snapshot->camera_feed;
    context.counter("rays", static_cast<double>(statistics.rays));
    context.counter("hits", static_cast<double>(statistics.hits));
    context.counter("packet_width", statistics.packet_width);
    context.counter("specular_pixels", static_cast<double>(statistics.specular_pixels));
    auto motion = std::make_shared<GBufferMotion>(gbuffer, FrameClock{fps_, snapshot->time_offset}, depth_tolerance_);
    dump(context, *gbuffer, *motion);
    previous_motion_ = motion;
    context.output<GBuffer>("gbuffer", std::move(gbuffer));
    context.output<MotionSource>("motion", std::shared_ptr<const MotionSource>(std::move(motion)));
  }

  // Each pixel's ray from the camera alone. `motion` reads the G-buffer when asked, by which
  // time the framework has filled in the other processes' rows.
  bool renders_by_band() const override { return true; }

 private:
  void dump(graph::Context& context, const GBuffer& gbuffer, const GBufferMotion& motion) const {
    if (!context.dump_wanted(graph::DumpKind::aux, "depth")) return;  // the three go together
    const int w = gbuffer.width, h = gbuffer.height;
    std::vector<float> depth(gbuffer.pixel_count());
    for (std::size_t i = 0; i < depth.size(); ++i)
      depth[i] = std::isfinite(gbuffer.view_depth[i]) ? gbuffer.view_depth[i] : 0.0f;
    context.dump(graph::DumpKind::aux, "depth", w, h, 1, std::move(depth));
    const float* normals = &gbuffer.shading_normal[0].x;
    context.dump(graph::DumpKind::aux, "normal", w, h, 3,
                 std::vector<float>(normals, normals + 3 * gbuffer.pixel_count()));
    // Motion toward the previous frame, as DESIGN.md "Outputs" defines the dump.
    const MotionField field = motion.toward(context.frame() - 1, previous_motion_.get());
    std::vector<float> rgb(3 * field.dx.size());
    for (std::size_t i = 0; i < field.dx.size(); ++i) {
      rgb[3 * i] = field.dx[i];
      rgb[3 * i + 1] = field.dy[i];
      rgb[3 * i + 2] = field.valid[i] ? 1.0f : 0.0f;
    }
    context.dump(graph::DumpKind::aux, "motion", w, h, 3, std::move(rgb));
  }

  double fps_;
  float depth_tolerance_;
  EyeRayOptions options_;
  std::shared_ptr<const GBufferMotion> previous_motion_;
};

}  // namespace

const graph::NodeDescriptor& eye_rays_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "eye_rays",
      .doc = "primary rays per 16x16 macroblock into a G-buffer, plus exact motion toward any frame",
      .inputs = {graph::port<accel::AccelState>("accel", "the acceleration structure at this frame"),
                 graph::port<scene::SceneSnapshot>("scene", "the scene at this frame (its camera)")},
      .outputs = {graph::port<GBuffer>("gbuffer", "what each pixel sees"),
                  graph::port<MotionSource>("motion", "exact motion of each pixel toward other frames")},
      .parameters = {{.name = "mode", .kind = graph::ParamKind::choice, .default_value = "packet",
                      .choices = {"packet", "stream", "single"}, .doc = "how eye rays are traced"},
                     {.name = "packet_width", .kind = graph::ParamKind::integer, .default_value = "0", .min = 0,
                      .max = 16, .doc = "16, 8 or 4; 0 the widest this CPU runs natively"},
                     {.name = "depth_tolerance", .kind = graph::ParamKind::real, .default_value = "0.02", .min = 0,
                      .max = 1, .doc = "relative depth difference that still counts as the same surface in another frame"},
                     {.name = "specular_bounces", .kind = graph::ParamKind::integer, .default_value = "8", .min = 0,
                      .max = 64, .doc = "mirror and glass events an eye path follows before the diffuse shading"}},
      .dumps = {{"depth", graph::DumpKind::aux, "view depth, 0 where no surface"},
                {"normal", graph::DumpKind::aux, "shading normals"},
                {"motion", graph::DumpKind::aux, "motion toward the previous frame: dx, dy, valid"}},
      .create = &graph::create_node<EyeRays>,
      .check =
          [](const graph::NodeSetup& setup, std::vector<graph::ParameterProblem>& problems) {
            const auto width = setup.parameters.integer("packet_width");
            if (width != 0 && width != 4 && width != 8 && width != 16)
              problems.push_back({"packet_width", "packet_width must be 0, 4, 8 or 16"});
          }};
  return descriptor;
}

}  // namespace r2m::camera

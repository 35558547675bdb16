// reproject: the threshold map computed after frame t-1 -> frame t's pixel grid, along the
// renderer's exact motion (ALGORITHMS.md §5, "ΔY(t) steers frame t+1, after motion
// compensation"; paper §5.3, backward reprojection).
//
// Every visible pixel of frame t takes its surface point (kept in its object's own space by
// the G-buffer) back to frame t-1: the object's transform and the camera of that frame give
// its exact image position and view depth there. Among the four pixels of frame t-1 nearest
// to that position, those showing the same object at a similar depth with a similar normal
// are valid correspondences; the value carried over is their bilinear mean, renormalised over
// the valid ones. A pixel with none (disoccluded, off-screen, background) has no threshold:
// the lightcut falls back to the 2 % rule there.
//
// | parameter         | type | default | range | doc                                                        |
// |-------------------|------|---------|-------|------------------------------------------------------------|
// | depth_tolerance   | real | 0.03    | 0..1  | relative view-depth difference still counted as the same surface |
// | normal_similarity | real | 0.9     | -1..1 | smallest cosine between the normals of corresponding pixels |
//
// Inputs: gbuffer (gbuffer of frame t), previous_gbuffer (gbuffer of frame t-1, back-edge),
// previous_map (threshold_map computed after frame t-1, back-edge).
// Outputs: map (threshold_map in frame t's grid; invalid where there is no correspondence).
// Counters: valid_fraction.
//
// Example:
//   reproject: {type: reproject, depth_tolerance: 0.03, normal_similarity: 0.9}
//   edges: [eye.gbuffer -> reproject.gbuffer, "eye.gbuffer -> reproject.previous_gbuffer {delay: 1}",
//           "threshold.map -> reproject.previous_map {delay: 1}", reproject.map -> indirect.threshold]
#include "nodes/reproject/reproject.h"

#include <algorithm>
#include <cmath>

#include <oneapi/tbb/parallel_for.h>

#include "graph/node.h"
#include "nodes/camera/camera_payloads.h"
#include "nodes/camera/gbuffer_motion.h"
#include "nodes/perceptual/perceptual_payloads.h"

namespace r2m::reproject {

namespace {

// World transform of an object at a G-buffer's time (identity for static objects, whose
// meshes are stored in world space).
glm::mat4 object_transform(const scene::Scene& scene, std::uint32_t object, double time) {
  const scene::Object& o = scene.objects[object];
  return o.dynamic ? o.motion.at(time) : glm::mat4(1.0f);
}

// A deforming object's shading normal at a pixel's barycentric point in `state`'s pose, world.
glm::vec3 pose_normal(const camera::GBuffer& g, std::size_t pixel, const scene::SceneState& state) {
  const std::uint32_t object = g.object_id[pixel];
  const scene::DeformedVertices& pose = *state.pose(object);
  const glm::uvec3 corners = g.scene->objects[object].mesh.triangles[g.primitive_id[pixel]];
  const glm::vec2 b = g.barycentric[pixel];
  const glm::vec3 n =
      (1.0f - b.x - b.y) * pose.normals[corners.x] + b.x * pose.normals[corners.y] + b.y * pose.normals[corners.z];
  const glm::mat3 normal_matrix = glm::inverse(glm::transpose(glm::mat3(state.object_transforms[object])));
  const glm::vec3 world = normal_matrix * n;
  const float length = glm::length(world);
  return length > 0.0f ? world / length : glm::vec3(0.0f);
}

}  // namespace

void reproject_map(const camera::GBuffer& current, const camera::GBuffer& previous,
                   const perceptual::ThresholdMap& previous_map, const ReprojectOptions& options,
                   perceptual::ThresholdMap& result) {
  const int width = current.width, height = current.height;
  result.frame = current.frame;
  result.width = width;
  result.height = height;
  result.threshold.assign(static_cast<std::size_t>(width) * height, 0.0f);
  result.valid.assign(result.threshold.size(), 0);
  if (previous.width != previous_map.width || previous.height != previous_map.height || !current.scene) return;
  const scene::Scene& scene = *current.scene;
  const int previous_width = previous.width, previous_height = previous.height;
  // Deforming objects: the surface point and normal in both frames' poses.
  const bool deforming = std::any_of(scene.objects.begin(), scene.objects.end(),
                                     [](const scene::Object& o) { return o.deforms(); });
  const scene::SceneState now_state = deforming ? scene.state_at(current.time) : scene::SceneState{};
  const scene::SceneState then_state = deforming ? scene.state_at(previous.time) : scene::SceneState{};

  oneapi::tbb::parallel_for(0, height, [&](int y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(y) * width + x;
      const std::uint32_t object = current.object_id[pixel];
      if (object == camera::kNoHit) continue;
      // The surface point and its normal at frame t-1.
      glm::vec3 point, normal;
      if (scene.objects[object].deforms()) {
        point = camera::surface_point_at(current, pixel, then_state);
        normal = pose_normal(current, pixel, then_state);
        // The G-buffer's normal faces the camera; the pose's faces the way its winding does.
        if (glm::dot(pose_normal(current, pixel, now_state), current.shading_normal[pixel]) < 0.0f) normal = -normal;
      } else {
        const glm::mat4 now = object_transform(scene, object, current.time);
        const glm::mat4 then = object_transform(scene, object, previous.time);
        point = glm::vec3(then * glm::vec4(current.object_position[pixel], 1.0f));
        const glm::mat3 normal_now_to_then = glm::inverse(glm::transpose(glm::mat3(then))) * glm::transpose(glm::mat3(now));
        normal = glm::normalize(normal_now_to_then * current.shading_normal[pixel]);
      }
      float depth = 0.0f;
      const glm::vec2 at = previous.camera.project(point, previous_width, previous_height, &depth);
      if (!(depth > 0.0f)) continue;
      // The four pixel centres around `at` (centres sit at +0.5).
      const float fx = at.x - 0.5f, fy = at.y - 0.5f;
      const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
      const float ax = fx - x0, ay = fy - y0;
      float weight_sum = 0.0f, value_sum = 0.0f;
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i) {
          const int px = x0 + i, py = y0 + j;
          if (px < 0 || py < 0 || px >= previous_width || py >= previous_height) continue;
          const std::size_t q = static_cast<std::size_t>(py) * previous_width + px;
          if (previous.object_id[q] != object || !previous_map.holds(q)) continue;
          if (std::abs(previous.view_depth[q] - depth) > options.depth_tolerance * depth) continue;
          if (glm::dot(previous.shading_normal[q], normal) < options.normal_similarity) continue;
          const float weight = (i ? ax : 1.0f - ax) * (j ? ay : 1.0f - ay) + 1e-6f;
          weight_sum += weight;
          value_sum += weight * previous_map.threshold[q];
        }
      if (weight_sum > 0.0f) {
        result.threshold[pixel] = value_sum / weight_sum;
        result.valid[pixel] = 1;
      }
    }
  });
}

namespace {

class Reproject : public graph::Node {
 public:
  explicit Reproject(const graph::NodeSetup& setup) {
    options_.depth_tolerance = static_cast<float>(setup.parameters.real("depth_tolerance"));
    options_.normal_similarity = static_cast<float>(setup.parameters.real("normal_similarity"));
  }

  void process(graph::Context& context) override {
    const auto current = context.input<camera::GBuffer>("gbuffer");
    const auto previous = context.input<camera::GBuffer>("previous_gbuffer");
    const auto previous_map = context.input<perceptual::ThresholdMap>("previous_map");
    auto map = std::make_shared<perceptual::ThresholdMap>();
    if (previous && previous_map) {
      reproject_map(*current, *previous, *previous_map, options_, *map);
    } else {
      // Frame 0 (or a pipeline without a map yet): nothing to carry over.
      map->frame = current->frame;
      map->width = current->width;
      map->height = current->height;
      map->threshold.assign(current->pixel_count(), 0.0f);
      map->valid.assign(current->pixel_count(), 0);
    }
    std::size_t valid = 0;
    for (std::uint8_t v : map->valid) valid += v;
    context.counter("valid_fraction", map->valid.empty() ? 0.0 : static_cast<double>(valid) / map->valid.size());
    context.output<perceptual::ThresholdMap>("map", std::move(map));
  }

 private:
  ReprojectOptions options_;
};

}  // namespace

const graph::NodeDescriptor& reproject_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "reproject",
      .doc = "carries the previous frame's threshold map into this frame's grid along the exact motion",
      .inputs = {graph::port<camera::GBuffer>("gbuffer", "this frame's G-buffer"),
                 graph::delayed_port<camera::GBuffer>("previous_gbuffer", "the previous frame's G-buffer",
                                                      "frame 0 has no previous frame: no pixel is valid"),
                 graph::delayed_port<perceptual::ThresholdMap>("previous_map",
                                                               "the threshold map computed after the previous frame",
                                                               "frame 0 has no map: no pixel is valid")},
      .outputs = {graph::port<perceptual::ThresholdMap>("map", "the previous map in this frame's grid")},
      .parameters = {{.name = "depth_tolerance", .kind = graph::ParamKind::real, .default_value = "0.03", .min = 0,
                      .max = 1, .doc = "relative view-depth difference still counted as the same surface"},
                     {.name = "normal_similarity", .kind = graph::ParamKind::real, .default_value = "0.9", .min = -1,
                      .max = 1, .doc = "smallest cosine between the normals of corresponding pixels"}},
      .create = &graph::create_node<Reproject>};
  return descriptor;
}

}  // namespace r2m::reproject

#pragma once
// Embree 3 acceleration structures for a Scene (DESIGN.md node `accel_update`).
//
// Layout: all static objects share one bottom-level scene built once at RTC_BUILD_QUALITY_HIGH;
// every rigid dynamic object has its own bottom-level scene, also built once. A deforming object
// (skin, morph targets) has a bottom level per top-level scene, refitted to each state's pose.
// A top-level scene instances them. An Embree scene may only be committed while nobody traces
// it, so each state handed out owns its top-level scene exclusively until it is released:
// SceneAccel keeps a small pool of top-level scenes and reuses one only when no AccelState
// refers to it any more (frames in flight each hold their own). Reusing an entry updates its
// instance transforms (rtcSetGeometryTransform + rtcCommitGeometry + rtcCommitScene), by
// refitting or by rebuilding its BVH as UpdateMode says. A scene without dynamic objects
// traces the static scene directly, with no instancing at all.
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include <embree3/rtcore.h>
#include <glm/glm.hpp>

#include "nodes/scene/scene.h"

namespace r2m::accel {

enum class UpdateMode {
  refit,    // RTC_SCENE_FLAG_DYNAMIC, instances at RTC_BUILD_QUALITY_REFIT: cheap per-frame update
  rebuild,  // top-level BVH rebuilt (RTC_BUILD_QUALITY_MEDIUM) every update: better trees
};

struct AccelOptions {
  UpdateMode update = UpdateMode::refit;
};

// What a hit looks like to shading: world-space surface attributes, interpolated and filtered.
struct SurfaceHit {
  std::uint32_t object = 0;    // index into Scene::objects
  std::uint32_t triangle = 0;  // index into that object's mesh
  std::uint32_t material = 0;  // index into Scene::materials
  glm::vec3 position{0.0f};         // world
  glm::vec3 object_position{0.0f};  // in the object's own (mesh) space: what motion re-transforms
  glm::vec3 shading_normal{0.0f};   // unit, world; flipped to the side the ray came from
  glm::vec3 geometric_normal{0.0f}; // unit, world; flipped to the side the ray came from
  glm::vec2 uv{0.0f};
  glm::vec3 albedo{0.0f};   // texture-filtered for the ray's footprint, times the vertex colours
  glm::vec3 emission{0.0f}; // radiance the surface emits (zero on its back side)
  bool front_face = true;   // the ray hit the side the winding's normal points to
};

class SceneAccel;

// The acceleration structure at one scene state. Immutable and safe to trace from any number
// of threads; hold it as std::shared_ptr<const AccelState>.
class AccelState {
 public:
  ~AccelState();
  AccelState(const AccelState&) = delete;
  AccelState& operator=(const AccelState&) = delete;

  const scene::Scene& scene() const { return *scene_; }
  const std::shared_ptr<const scene::Scene>& scene_ptr() const { return scene_; }
  const scene::SceneState& state() const { return state_; }
  RTCScene handle() const { return top_; }
  // Whether rtcIntersect16/rtcOccluded16 run natively on this CPU (else Embree emulates them).
  int native_packet_width() const;

  // The object and triangle behind an Embree hit (instID/geomID/primID).
  std::uint32_t object_of(const RTCHit& hit) const;
  // Interpolated, filtered attributes of a hit. `cone_spread` is the ray's footprint growth per
  // unit distance (CameraState::pixel_spread for eye rays), used to filter textures.
  SurfaceHit surface(const RTCHit& hit, const glm::vec3& ray_direction, float ray_t, float cone_spread) const;
  // The same from an object and triangle with barycentrics (u, v) weighting corners 1 and 2.
  SurfaceHit surface(std::uint32_t object, std::uint32_t triangle, float u, float v, const glm::vec3& ray_direction,
                     float ray_t, float cone_spread) const;

  // Closest hit of one ray; false when it misses. `ray_t` receives the hit parameter.
  bool intersect(const glm::vec3& origin, const glm::vec3& direction, float t_near, float t_far, RTCHit* hit,
                 float* ray_t) const;
  void intersect16(const int* valid, RTCRayHit16& rays, bool coherent) const;
  void intersect_stream(RTCRayHit* rays, unsigned count, bool coherent) const;

  // Shadow rays: true when anything lies on the segment (t_near, t_far).
  bool occluded(const glm::vec3& origin, const glm::vec3& direction, float t_near, float t_far) const;
  // Packets: on return rays.tfar[i] is -infinity for occluded lanes (Embree's convention).
  // `coherent`: the lanes start close together and point the same way (a tile's rays to one light).
  void occluded16(const int* valid, RTCRay16& rays, bool coherent = false) const;
  // Eight lanes, for machines whose native width is 8 (in parts of 4 where it is less).
  void occluded8(const int* valid, RTCRay8& rays, bool coherent = false) const;
  // Streams of single rays: rays[i].tfar is -infinity where occluded.
  void occluded_stream(RTCRay* rays, unsigned count) const;

  const glm::mat4& object_transform(std::uint32_t object) const { return state_.object_transforms[object]; }
  // An object's vertices in its own space at this state: its pose where it deforms.
  const std::vector<glm::vec3>& object_positions(std::uint32_t object) const {
    return state_.positions(scene_->objects[object], object);
  }
  // World to object (mesh) space: rays in this space meet the mesh's own vertices.
  const glm::mat4& object_inverse_transform(std::uint32_t object) const { return inverse_transforms_[object]; }

 private:
  friend class SceneAccel;
  struct Shared;
  struct TopLevel;
  AccelState() = default;

  std::shared_ptr<const scene::Scene> scene_;
  scene::SceneState state_;
  std::shared_ptr<Shared> shared_;
  std::shared_ptr<TopLevel> top_level_;  // exclusively ours while this state lives
  RTCScene top_ = nullptr;
  std::vector<glm::mat3> normal_matrices_;  // per object: inverse transpose of the transform
  std::vector<glm::mat4> inverse_transforms_;
};

// Builds the static and per-object bottom-level scenes once per Scene (shared by every
// SceneAccel over the same Scene, e.g. the sessions of `r2m serve`), then hands out an AccelState per
// scene state. update() is meant to be called from one thread at a time (the accel_update
// node); the states it returns are used concurrently.
class SceneAccel {
 public:
  SceneAccel(std::shared_ptr<const scene::Scene> scene, AccelOptions options = {});
  ~SceneAccel();
  SceneAccel(const SceneAccel&) = delete;
  SceneAccel& operator=(const SceneAccel&) = delete;

  std::shared_ptr<const AccelState> update(const scene::SceneState& state);
  const AccelOptions& options() const { return options_; }
  // Top-level scenes created so far (bounded by the states alive at once, plus one).
  std::size_t top_level_count() const;
  // Time to build the bottom levels; 0 when another SceneAccel over the same Scene already had
  // them (they are shared, read-only: see accel.cpp).
  double static_build_ms() const { return static_build_ms_; }
  bool shares_bottom_levels_with(const SceneAccel& other) const;

 private:
  static std::shared_ptr<AccelState::Shared> build_bottom_levels(const scene::Scene& scene);
  static std::shared_ptr<AccelState::Shared> bottom_levels_of(const scene::Scene& scene, bool& built);

  std::shared_ptr<const scene::Scene> scene_;
  AccelOptions options_;
  std::shared_ptr<AccelState::Shared> shared_;
  std::vector<std::shared_ptr<AccelState::TopLevel>> pool_;
  mutable std::mutex mutex_;
  double static_build_ms_ = 0.0;
};

}  // namespace r2m::accel

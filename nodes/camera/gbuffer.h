#pragma once
// The eye-ray G-buffer (DESIGN.md node `eye_rays`): per pixel, what the primary ray hit.
// Row-major, row 0 at the top of the image; pixel (x, y) was traced through its centre.
//
// A pixel seen through mirrors or glass (specular_bounces > 0) holds two surfaces. What the
// shading reads -- position, normals, albedo, emission -- is the surface at the end of the
// specular path, its albedo and emission already multiplied by the path's throughput. What
// motion and reprojection read -- object_id, primitive_id, barycentric, object_position,
// view_depth -- is the first surface, the mirror, with object_position the mirror image point
// (the end point unfolded onto the eye ray: eye + unit ray * path length) in the mirror's
// object space, and view_depth that point's depth. So the mirror's content moves as a virtual
// object carried by the mirror: exact for a plane mirror at rest under any camera motion, and
// for the reflection of distant surroundings in a moving mirror; the reflection of something
// that moves by itself is not followed. (A deforming mirror keeps its own surface point.)
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "nodes/scene/camera_feed.h"
#include "nodes/scene/scene.h"

namespace r2m::camera {

inline constexpr std::uint32_t kNoHit = std::numeric_limits<std::uint32_t>::max();

struct GBuffer {
  int width = 0;
  int height = 0;
  int frame = 0;
  double time = 0.0;
  std::shared_ptr<const scene::Scene> scene;  // whose objects the ids index
  scene::CameraState camera;                  // the camera the rays came from
  std::uint64_t scene_version = 0;            // SceneState::version of the traced state
  // Where other frames' cameras are when a client steers the camera (SceneSnapshot::camera_feed);
  // null: they are the scene path's, scene->state_at(time).
  std::shared_ptr<const scene::CameraFeed> camera_feed;

  std::vector<glm::vec3> position;          // world hit point
  std::vector<glm::vec3> object_position;   // the hit in its object's mesh space (for motion)
  // The hit's barycentrics (u, v weight corners 1 and 2 of primitive_id): where a deforming
  // object's surface point is in another pose.
  std::vector<glm::vec2> barycentric;
  std::vector<glm::vec3> shading_normal;    // unit, facing the camera
  std::vector<glm::vec3> geometric_normal;  // unit, facing the camera
  std::vector<glm::vec3> albedo;            // texture-filtered for the pixel footprint
  std::vector<glm::vec3> emission;          // radiance emitted toward the camera
  std::vector<float> view_depth;            // along the camera's forward axis; +inf for background
  std::vector<float> distance;              // from the eye; +inf for background
  std::vector<std::uint32_t> object_id;     // Scene::objects index, kNoHit for background
  std::vector<std::uint32_t> primitive_id;  // triangle in that object's mesh
  // Specular events on the eye path (0: the surface is seen directly). Such pixels are view
  // dependent: their content changes when the camera moves even if nothing else does, so a reuse
  // of shading across frames must not carry them over.
  std::vector<std::uint8_t> specular_bounces;

  GBuffer() = default;
  GBuffer(int w, int h) { resize(w, h); }
  void resize(int w, int h) {
    width = w;
    height = h;
    const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    position.assign(n, glm::vec3(0.0f));
    object_position.assign(n, glm::vec3(0.0f));
    barycentric.assign(n, glm::vec2(0.0f));
    shading_normal.assign(n, glm::vec3(0.0f));
    geometric_normal.assign(n, glm::vec3(0.0f));
    albedo.assign(n, glm::vec3(0.0f));
    emission.assign(n, glm::vec3(0.0f));
    view_depth.assign(n, std::numeric_limits<float>::infinity());
    distance.assign(n, std::numeric_limits<float>::infinity());
    object_id.assign(n, kNoHit);
    primitive_id.assign(n, kNoHit);
    specular_bounces.assign(n, 0);
  }
  std::size_t pixel_count() const { return view_depth.size(); }
  bool hit(std::size_t pixel) const { return object_id[pixel] != kNoHit; }
};

}  // namespace r2m::camera

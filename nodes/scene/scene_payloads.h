#pragma once
// Payload types of the scene stage: the scene and its state at one frame, which scene_source
// sends and the acceleration, eye-ray and shading stages read.
#include <memory>

#include "graph/payload.h"
#include "nodes/scene/camera_feed.h"
#include "nodes/scene/scene.h"

namespace r2m::scene {

// The scene at one frame: the immutable scene shared by every frame, and its state then.
struct SceneSnapshot {
  int frame = 0;
  double time_offset = 0.0;  // scene time of frame 0: time = time_offset + frame / fps
  std::shared_ptr<const Scene> scene;
  SceneState state;
  // Set when the camera comes from a CameraFeed (a streaming client) instead of the scene's
  // path: state.camera is then the feed's camera for this frame, and other frames' cameras
  // must be read from here, not from scene->state_at (exact motion toward them).
  std::shared_ptr<const CameraFeed> camera_feed;
};

}  // namespace r2m::scene

R2M_PAYLOAD_TYPE(r2m::scene::SceneSnapshot, "scene",
                 "the scene and its state at this frame (object transforms, lights, camera)")

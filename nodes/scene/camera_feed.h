#pragma once
// A camera steered from outside the pipeline (a streaming client's mouse and keys), for
// scene_source to use instead of the scene's camera path.
//
// Exact motion needs every frame's camera to be fixed once, when the frame starts, and to stay
// readable for the frames that later predict from it: eye_rays' motion toward frame r projects
// with frame r's camera. So the feed keeps two things: the camera the client asks for now
// (`steer`, any thread, any time) and the history of cameras it handed out per frame (`fix`,
// called by scene_source once per frame). A frame's recorded camera never changes afterwards,
// which is what keeps a run deterministic given the recorded cameras.
//
// The streaming server makes one per session and provides it to the session's nodes as a
// service (graph/services.h); scene_source uses it when it is there.
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "nodes/scene/scene.h"

namespace r2m::scene {

class CameraFeed {
 public:
  // `history_frames`: how many recorded frames are kept (older ones are forgotten); far more than
  // any reference distance an encoder or the threshold reprojection asks for.
  explicit CameraFeed(CameraState initial, int history_frames = 256);

  // The camera the next frames should use.
  void steer(const CameraState& camera);
  CameraState current() const;

  // The camera for `frame`: the first call for a frame records what is current then; later
  // calls for it return the recorded one.
  CameraState fix(int frame);
  // The camera recorded for `frame`, if it was fixed and is still in the history.
  std::optional<CameraState> recorded(int frame) const;
  // When `frame`'s camera was fixed (the frame started), for end-to-end latency.
  std::optional<std::chrono::steady_clock::time_point> fixed_at(int frame) const;

  // The content hash of a camera, as SceneState::camera_version hashes it.
  static std::uint64_t content_hash(const CameraState& camera);

 private:
  mutable std::mutex mutex_;
  CameraState current_;
  struct Fixed {
    CameraState camera;
    std::chrono::steady_clock::time_point at;
  };
  std::map<int, Fixed> history_;
  int history_frames_;
};

}  // namespace r2m::scene

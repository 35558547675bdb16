#include "nodes/scene/camera_feed.h"

namespace r2m::scene {

CameraFeed::CameraFeed(CameraState initial, int history_frames)
    : current_(initial), history_frames_(std::max(2, history_frames)) {}

void CameraFeed::steer(const CameraState& camera) {
  std::lock_guard lock(mutex_);
  current_ = camera;
}

CameraState CameraFeed::current() const {
  std::lock_guard lock(mutex_);
  return current_;
}

CameraState CameraFeed::fix(int frame) {
  std::lock_guard lock(mutex_);
  auto [where, inserted] = history_.try_emplace(frame, Fixed{current_, std::chrono::steady_clock::now()});
  if (inserted)
    while (!history_.empty() && history_.begin()->first <= frame - history_frames_) history_.erase(history_.begin());
  return where->second.camera;
}

std::optional<CameraState> CameraFeed::recorded(int frame) const {
  std::lock_guard lock(mutex_);
  auto where = history_.find(frame);
  if (where == history_.end()) return std::nullopt;
  return where->second.camera;
}

std::optional<std::chrono::steady_clock::time_point> CameraFeed::fixed_at(int frame) const {
  std::lock_guard lock(mutex_);
  auto where = history_.find(frame);
  if (where == history_.end()) return std::nullopt;
  return where->second.at;
}

std::uint64_t CameraFeed::content_hash(const CameraState& camera) {
  // FNV-1a over the bytes, as the scene's own ContentHash does it.
  std::uint64_t value = 0xcbf29ce484222325ull;
  const auto* bytes = reinterpret_cast<const unsigned char*>(&camera);
  for (std::size_t i = 0; i < sizeof(CameraState); ++i) {
    value ^= bytes[i];
    value *= 0x100000001b3ull;
  }
  return value;
}

}  // namespace r2m::scene

#include "nodes/sink/stream_channel.h"

#include <algorithm>
namespace r2m::sink {

void StreamChannel::set_consumer(Consumer consumer) {
  std::lock_guard lock(mutex_);
  consumer_ = std::move(consumer);
}

void StreamChannel::acknowledge(int frames, std::int64_t bits) {
  {
    std::lock_guard lock(mutex_);
    frames_in_flight_ = std::max(0, frames_in_flight_ - frames);
    bits_in_flight_ = frames_in_flight_ == 0 ? 0 : std::max<std::int64_t>(0, bits_in_flight_ - bits);
  }
  room_.notify_all();
}

int StreamChannel::frames_in_flight() const {
  std::lock_guard lock(mutex_);
  return frames_in_flight_;
}

std::int64_t StreamChannel::bits_in_flight() const {
  std::lock_guard lock(mutex_);
  return bits_in_flight_;
}

void StreamChannel::set_in_flight_limits(int frames, std::int64_t bits) {
  {
    std::lock_guard lock(mutex_);
    frame_limit_ = std::max(1, frames);
    bit_limit_ = std::max<std::int64_t>(1, bits);
  }
  room_.notify_all();
}

bool StreamChannel::wait_for_room(int max_in_flight) {
  std::unique_lock lock(mutex_);
  auto has_room = [&] { return closed_.load() || room_locked(max_in_flight); };
  if (!has_room()) {
    const auto begin = std::chrono::steady_clock::now();
    room_.wait(lock, has_room);
    waited_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  }
  return !closed_.load();
}

bool StreamChannel::has_room(int max_in_flight) const {
  std::lock_guard lock(mutex_);
  return room_locked(max_in_flight);
}

bool StreamChannel::room_locked(int max_in_flight) const {
  return frames_in_flight_ == 0 ||
         (frames_in_flight_ < std::min(max_in_flight, frame_limit_) && bits_in_flight_ < bit_limit_);
}

double StreamChannel::waited_seconds() const {
  std::lock_guard lock(mutex_);
  return waited_seconds_;
}

void StreamChannel::deliver(std::vector<std::uint8_t> transport_stream, const StreamFrameReport& report) {
  Consumer consumer;
  {
    std::lock_guard lock(mutex_);
    ++frames_in_flight_;
    bits_in_flight_ += report.bits;
    consumer = consumer_;
  }
  if (consumer) consumer(std::move(transport_stream), report);
}

void StreamChannel::close() {
  {
    std::lock_guard lock(mutex_);
    closed_.store(true);
  }
  room_.notify_all();
}

}  // namespace r2m::sink

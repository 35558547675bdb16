#pragma once
// The meeting point of one streaming session's pipeline and its network connection (r2m serve).
//
// The pipeline side (stream_bitrate, stream_sink) and the server side share a StreamChannel: the
// server makes one per client and provides it to the session's nodes as a service
// (graph/services.h). Through it:
//  - stream_sink hands over each frame's MPEG-TS bytes and report (deliver), after waiting
//    until the client has room (wait_for_room): fewer frames and fewer bits in flight than the
//    limits the server sets from its estimate of the link (set_in_flight_limits). The client's
//    backlog paces the renderer, so a slow link costs the server less work and the frames it
//    could not take soon are not rendered, instead of queueing without bound;
//  - the server sets the CBR target it measured for this client (set_bitrate_target), which
//    stream_bitrate reads every frame and hands to mpeg_encode;
//  - closing the channel (the client left) makes stream_sink end the run.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace r2m::sink {

struct StreamFrameReport {
  int frame = 0;
  char picture_type = 'I';
  int qscale = 0;
  std::int64_t bits = 0;
  double bitrate_target = 0.0;  // bit/s the encoder coded this picture for
  bool repeated = false;        // a picture the encoder coded as a repeat of its reference
};

class StreamChannel {
 public:
  using Consumer = std::function<void(std::vector<std::uint8_t> transport_stream, const StreamFrameReport&)>;

  // The server's receiver of frames; set before the pipeline starts.
  void set_consumer(Consumer consumer);

  // Frames (and their bits) delivered but not yet acknowledged by the client: deliver adds one,
  // the server calls acknowledge when the page reports frames shown (or dropped).
  void acknowledge(int frames, std::int64_t bits);
  int frames_in_flight() const;
  std::int64_t bits_in_flight() const;
  // The server's limits beyond the sink's own frame limit; none until set.
  void set_in_flight_limits(int frames, std::int64_t bits);
  // Blocks until fewer than `max_in_flight` frames (and fewer than the server's limits of
  // frames and bits, though one frame may always go) are in flight, or the channel is closed
  // (then false).
  bool wait_for_room(int max_in_flight);
  bool has_room(int max_in_flight) const;
  // Seconds the pipeline has spent in wait_for_room so far: what the client, not rendering,
  // cost (the server tells the renderer's own frame rate from it).
  double waited_seconds() const;
  void deliver(std::vector<std::uint8_t> transport_stream, const StreamFrameReport& report);

  void set_bitrate_target(double bits_per_second) { bitrate_target_.store(bits_per_second); }
  double bitrate_target() const { return bitrate_target_.load(); }

  void close();
  bool closed() const { return closed_.load(); }

 private:
  bool room_locked(int max_in_flight) const;  // with mutex_ held

  mutable std::mutex mutex_;
  std::condition_variable room_;
  Consumer consumer_;
  int frames_in_flight_ = 0;
  std::int64_t bits_in_flight_ = 0;
  int frame_limit_ = 1 << 30;
  std::int64_t bit_limit_ = std::int64_t{1} << 62;
  double waited_seconds_ = 0;
  std::atomic<double> bitrate_target_{0.0};
  std::atomic<bool> closed_{false};
};

}  // namespace r2m::sink

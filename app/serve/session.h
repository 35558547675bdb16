#pragma once
// One client's rendering session: its own pipeline instance (graph::Pipeline built from the
// streaming YAML, with its own camera, encoder rate control and, where the pipeline has them,
// threshold maps) over the process's shared scene (scene::shared_scene), run unbounded
// (frames 0 .. 2^30) by graph::run_pipeline on the session's thread.
//
// Wiring per session: the session's CameraFeed (steered by the client) and StreamChannel (its
// bitrate target, and the TS frames paced by acks) are services the nodes find in their setup
// (graph/services.h): a camera-steerable scene source, a stream_rate node and the stream sink
// use them. Nodes are found by role (graph/roles.h), never by type name, and adjusted by
// parameter overrides before the pipeline is instantiated:
//   every threshold_map node    gamma = the page's display gamma, when it sent one (?gamma=)
//   every rate_controlled node  bitrate, vbv_buffer scaled by the served pixels over the pipeline's
// so nothing in the pipeline knows about sockets.
//
// Bandwidth adaptation: the page acknowledges each frame it has decoded and shown; the
// session's LinkEstimator (link_estimator.h) turns the acknowledgements into a delivery rate
// and a queueing delay, chooses the rate to send at (near the link's when the link is the
// bottleneck) and the frames and bits that may be in flight, which the stream channel
// enforces (frames beyond them are not rendered). The encoder spends target / fps bits a frame;
// a renderer slower than `fps` sends correspondingly fewer a second, so the target handed to
// stream_bitrate is the send rate scaled by fps over the frame rate the renderer reaches by
// itself (its time not spent waiting for room), and by a slow correction that brings the bits
// actually sent over two seconds to the send rate. mpeg_encode's rate control then picks the
// qscale, within its qscale_step of the last picture's, and the perceptual model turns a
// coarser qscale into larger thresholds and smaller cuts.
//
// The session times its lightcut shaders (the nodes with the lightcut_shader role) through the
// run's per-node hook (RunOptions::on_node_processed) and reads the mean threshold they were
// given, for the page.
//
// Client messages (JSON text, at most ServerLimits::max_message_bytes):
//   {"type":"camera","op":"orbit"|"look","yaw":rad,"pitch":rad,"seq":n}
//   {"type":"camera","op":"walk","forward":f,"right":r,"up":u,"seq":n}  (fractions of the scene size)
//       seq (optional) numbers the page's camera moves; each frame's stats carry the last one
//       its camera includes (camera_seq), so the page can time a key press to the screen
//   {"type":"ack","frame":N}   (frame N decoded and shown; one for a frame not sent is refused)
//   {"type":"display","gamma":g}   (the page's display gamma; the one that counts comes with the
//                                   upgrade request as ?gamma=g, before the pipeline is built)
// Server messages: binary MPEG-TS (one frame each); JSON text {"type":"stats",...} after each,
// {"type":"hello",...} first, {"type":"error","message":...,"fatal":bool}: fatal before the
// server closes the connection (a refusal, or a session whose pipeline failed: close code
// 1011), not fatal for a client message that was refused.
#include <atomic>
#include <chrono>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>

#include "app/serve/camera_control.h"
#include "app/serve/link_estimator.h"
#include "graph/pipeline.h"
#include "nodes/scene/camera_feed.h"
#include "nodes/sink/stream_channel.h"

namespace r2m::serve {

struct LightcutTiming;  // session.cpp

struct SessionSettings {
  std::filesystem::path pipeline;
  int width = 0, height = 0;  // 0: the pipeline's
  int threads = 0;
  int max_messages_per_second = 200;
  double display_gamma = 0;  // the client's display gamma for dct_threshold (1..3); 0: the pipeline's
};

class Session {
 public:
  // `send(text_or_bytes, binary)` queues a message to the client; it is called from the
  // session's thread and must be thread-safe.
  using Sender = std::function<void(std::string message, bool binary)>;
  // Called from the session's thread when its pipeline ended without the client leaving (a
  // node failed): the server tells the client `why` and closes the connection.
  using Ended = std::function<void(std::string why)>;

  // Builds and instantiates the pipeline; throws graph::PipelineError or std::exception.
  Session(int id, const SessionSettings& settings, Sender send, Ended ended = {});
  ~Session();  // stops and joins
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  void start();
  // The client left: the pipeline ends at its next frame; joins the session's thread.
  void stop();

  // One client message; false when it was malformed or over the rate limit (then ignored).
  bool handle_message(std::string_view text);

  int id() const { return id_; }
  int frames_sent() const { return frames_sent_.load(); }
  static int live_sessions() { return live_.load(); }

 private:
  void run();
  void on_frame(std::vector<std::uint8_t> transport_stream, const sink::StreamFrameReport& report);
  bool on_ack(int frame);  // false: refused (a frame never sent)
  void adapt(std::chrono::steady_clock::time_point now);  // with mutex_ held
  int camera_sequence_at(std::chrono::steady_clock::time_point fixed) const;  // with mutex_ held
  bool within_rate_limit();

  int id_;
  SessionSettings settings_;
  Sender send_;
  Ended ended_;
  graph::Services services_;  // the nodes' host objects; outlives them
  graph::Pipeline pipeline_;
  std::shared_ptr<scene::CameraFeed> feed_;
  std::shared_ptr<sink::StreamChannel> channel_;
  int max_in_flight_ = 3;

  std::mutex mutex_;  // guards what follows
  std::unique_ptr<CameraControl> control_;
  std::unique_ptr<LinkEstimator> link_;
  std::chrono::steady_clock::time_point last_frame_at_{};
  double waited_at_last_frame_ = 0;
  double busy_frame_seconds_ = 0;  // smoothed time a frame takes the pipeline when it need not wait
  int last_qscale_ = 0;
  double bitrate_target_ = 2e6;    // what stream_bitrate hands the encoder
  double correction_ = 1.0;        // of the encoder's target, so that what is sent is the send rate
  std::deque<std::pair<std::chrono::steady_clock::time_point, std::int64_t>> sent_bits_;  // the last two seconds'
  std::chrono::steady_clock::time_point last_correction_{};
  double latency_ms_ = 0, display_gamma_ = 2.2;
  std::deque<std::pair<std::chrono::steady_clock::time_point, int>> camera_moves_;  // when each seq was steered
  std::int64_t refused_acks_ = 0;
  std::shared_ptr<LightcutTiming> lightcut_timing_;
  double message_tokens_ = 0;
  std::chrono::steady_clock::time_point tokens_at_{};
  std::int64_t malformed_ = 0;

  std::atomic<int> frames_sent_{0};
  std::thread thread_;
  std::atomic<bool> stopped_{false};
  static std::atomic<int> live_;
};

}  // namespace r2m::serve

#include "app/serve/session.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "graph/executor.h"
#include "nodes/all_nodes.h"
#include "nodes/perceptual/perceptual_payloads.h"
#include "nodes/scene/scene_source.h"

namespace r2m::serve {

std::atomic<int> Session::live_{0};

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kLiveLastFrame = 1 << 30;  // "unbounded": 414 days at 30 frames/s
constexpr double kMinimumTarget = 5e4, kMaximumTarget = 1.2e7;
constexpr int kFinestQscale = 2;  // MPEG-1's quantiser_scale code 1
constexpr std::size_t kCameraMovesKept = 256;
constexpr auto kSentWindow = std::chrono::seconds(2);
constexpr auto kCorrectionInterval = std::chrono::milliseconds(250);

double milliseconds(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

}  // namespace

// Per frame: the summed time of the session's lightcut nodes and the mean threshold ΔY they
// stopped at, kept for the last frames only.
struct LightcutTiming {
  struct Sample {
    double ms = 0;
    double mean_threshold = -1;  // -1: no threshold map (frame 0, or no coupling)
  };
  std::mutex mutex;
  std::map<int, Sample> frames;

  void add(int frame, double ms, double mean_threshold) {
    std::lock_guard lock(mutex);
    Sample& sample = frames[frame];
    sample.ms += ms;
    if (mean_threshold >= 0) sample.mean_threshold = mean_threshold;
    while (frames.size() > 64) frames.erase(frames.begin());
  }
  std::optional<Sample> take(int frame) {
    std::lock_guard lock(mutex);
    const auto where = frames.find(frame);
    if (where == frames.end()) return std::nullopt;
    Sample sample = where->second;
    frames.erase(frames.begin(), std::next(where));
    return sample;
  }
};

namespace {

// The mean threshold ΔY a lightcut shader was given this frame; -1 without a map.
double mean_threshold_of(const graph::Context& context) {
  if (!context.setup().input_connected("threshold")) return -1;
  const auto map = context.input<perceptual::ThresholdMap>("threshold");
  if (!map) return -1;
  double sum = 0;
  std::size_t counted = 0;
  for (std::size_t i = 0; i < map->threshold.size(); ++i)
    if (map->holds(i)) {
      sum += map->threshold[i];
      ++counted;
    }
  return counted ? sum / static_cast<double>(counted) : -1;
}

}  // namespace

Session::Session(int id, const SessionSettings& settings, Sender send, Ended ended)
    : id_(id), settings_(settings), send_(std::move(send)), ended_(std::move(ended)) {
  ++live_;
  graph::PipelineLoader loader(nodes::registry());
  graph::Diagnostics diagnostics;
  pipeline_ = loader.parse_file(settings.pipeline, diagnostics);
  pipeline_.info.first_frame = 0;
  pipeline_.info.last_frame = kLiveLastFrame;
  const double pipeline_pixels = static_cast<double>(pipeline_.info.width) * pipeline_.info.height;
  if (settings.width > 0) pipeline_.info.width = settings.width;
  if (settings.height > 0) pipeline_.info.height = settings.height;
  // The first target is the pipeline's (stream_bitrate's `bitrate`) at its resolution, scaled
  // by the pixels of the one served: a small stream should not start at a large one's rate.
  const double pixel_ratio = static_cast<double>(pipeline_.info.width) * pipeline_.info.height / std::max(1.0, pipeline_pixels);
  loader.create(pipeline_, diagnostics);
  // The pipeline's own values first, read by role: the session's overrides derive from them.
  // Their problems are reported by the pass that applies the overrides.
  graph::Diagnostics first_pass;
  loader.apply_parameters(pipeline_, {}, first_pass);
  std::vector<graph::ParameterOverride> overrides;
  int sinks = 0, steerable = 0;
  for (const graph::NodeInstance& node : pipeline_.nodes) {
    if (!node.descriptor) continue;
    const graph::NodeDescriptor& descriptor = *node.descriptor;
    const graph::ParameterSet& parameters = node.setup.parameters;
    auto constant = [&](const char* name) { return parameters.contains(name) && !parameters.value(name).is_scheduled(); };
    if (descriptor.has_role(graph::Role::camera_steerable)) ++steerable;
    if (descriptor.has_role(graph::Role::threshold_map) && settings.display_gamma > 0)
      overrides.push_back({node.name, "gamma", fmt::format("{}", settings.display_gamma)});
    if (descriptor.has_role(graph::Role::rate_controlled)) {
      // The starting CBR target and the VBV buffer are the pipeline's at its resolution; a
      // smaller stream gets them in proportion, so its buffer holds as many frames.
      for (const char* name : {"bitrate", "vbv_buffer"})
        if (constant(name)) overrides.push_back({node.name, name, fmt::format("{}", parameters.real(name) * pixel_ratio)});
    }
    if (descriptor.has_role(graph::Role::stream_rate) && constant("bitrate"))
      bitrate_target_ = parameters.real("bitrate") * pixel_ratio;
    if (descriptor.has_role(graph::Role::stream_sink)) {
      ++sinks;
      if (constant("max_in_flight")) max_in_flight_ = static_cast<int>(parameters.integer("max_in_flight"));
    }
  }
  if (sinks != 1)
    diagnostics.error({settings.pipeline.string(), 0, 0},
                      fmt::format("a streaming pipeline needs exactly one stream sink (such as stream_sink), this one "
                                  "has {}",
                                  sinks));
  if (steerable == 0)
    spdlog::warn("{}: no node takes the client's camera (such as scene_source); the view will not move",
                 settings.pipeline.string());
  loader.apply_parameters(pipeline_, overrides, diagnostics);
  loader.link(pipeline_, diagnostics);
  loader.validate(pipeline_, diagnostics);
  if (!diagnostics.empty()) {
    --live_;
    throw graph::PipelineError(std::move(diagnostics));
  }

  // The camera starts where the scene's path starts; the client steers it from there.
  const auto scene = scene::shared_scene(pipeline_.info.scene_file);
  const scene::SceneState start = scene->state_at(0.0);
  control_ = std::make_unique<CameraControl>(start.camera, scene->bounds(start).diagonal());
  feed_ = std::make_shared<scene::CameraFeed>(start.camera);
  channel_ = std::make_shared<sink::StreamChannel>();
  channel_->set_bitrate_target(bitrate_target_);
  channel_->set_consumer([this](std::vector<std::uint8_t> bytes, const sink::StreamFrameReport& report) {
    on_frame(std::move(bytes), report);
  });
  services_.provide(feed_);
  services_.provide(channel_);
  lightcut_timing_ = std::make_shared<LightcutTiming>();
  graph::Diagnostics instantiate_diagnostics;
  loader.instantiate(pipeline_, nullptr, instantiate_diagnostics, &services_);
  if (!instantiate_diagnostics.empty()) {
    --live_;
    throw graph::PipelineError(std::move(instantiate_diagnostics));
  }
  if (settings.display_gamma > 0) display_gamma_ = settings.display_gamma;
  LinkSettings link;
  link.initial_rate = bitrate_target_;
  link.min_rate = kMinimumTarget;
  link.max_rate = kMaximumTarget;
  link.max_frames_in_flight = max_in_flight_;
  link_ = std::make_unique<LinkEstimator>(link);
  tokens_at_ = Clock::now();
  message_tokens_ = settings_.max_messages_per_second;
  send_(nlohmann::json{{"type", "hello"},
                       {"session", id_},
                       {"width", pipeline_.info.width},
                       {"height", pipeline_.info.height},
                       {"fps", pipeline_.info.fps},
                       {"pipeline", pipeline_.info.name}}
            .dump(),
        false);
}

Session::~Session() {
  stop();
  --live_;
}

void Session::start() { thread_ = std::thread([this] { run(); }); }

void Session::run() {
  graph::RunOptions options;
  options.threads = settings_.threads;
  options.profile_window_frames = 300;
  // The lightcut shaders' time and the mean threshold they stopped at, for the page.
  options.on_node_processed = [timing = lightcut_timing_](const graph::Context& context, double ms) {
    if (context.setup().descriptor->has_role(graph::Role::lightcut_shader))
      timing->add(context.frame(), ms, mean_threshold_of(context));
  };
  graph::RunResult result = graph::run_pipeline(pipeline_, options);
  spdlog::info("session {} ended after {} frames", id_, frames_sent_.load());
  // The client did not leave: the pipeline failed (or ran out of frames). The page must hear
  // it and be disconnected, so that it says so and reconnects, and the slot is freed.
  if (!channel_->closed()) {
    const std::string why = result.failure ? result.failure->format() : "the stream ended";
    if (result.failure) spdlog::error("session {}: {}", id_, why);
    if (ended_) ended_(why);
  }
}

void Session::stop() {
  if (stopped_.exchange(true)) return;
  channel_->close();
  if (thread_.joinable()) thread_.join();
  // The nodes (accel, buffers, encoder) go with the session, not with the server.
  pipeline_.nodes.clear();
}

void Session::on_frame(std::vector<std::uint8_t> transport_stream, const sink::StreamFrameReport& report) {
  const Clock::time_point now = Clock::now();
  const std::optional<LightcutTiming::Sample> lightcut = lightcut_timing_->take(report.frame);
  nlohmann::json stats;
  {
    std::lock_guard lock(mutex_);
    link_->sent(report.frame, report.bits, now);
    sent_bits_.emplace_back(now, report.bits);
    last_qscale_ = report.qscale;
    // How long a frame takes the pipeline when it need not wait for room: the renderer's own
    // pace. The first frame (scene, BVH and photons set up) is no measure of it.
    const double waited = channel_->waited_seconds();
    double frame_ms = 0;
    if (last_frame_at_ != Clock::time_point{}) {
      const double interval = std::chrono::duration<double>(now - last_frame_at_).count();
      frame_ms = 1000.0 * interval;
      const double busy = std::max(interval - (waited - waited_at_last_frame_), 1e-3);
      // Over about twenty frames: the encoder's target is the send rate scaled by it, and a
      // target that follows each frame's time would move the qscale with it.
      busy_frame_seconds_ = busy_frame_seconds_ > 0 ? 0.95 * busy_frame_seconds_ + 0.05 * busy : busy;
    }
    last_frame_at_ = now;
    waited_at_last_frame_ = waited;
    adapt(now);
    const auto fixed = feed_->fixed_at(report.frame);
    stats = {{"type", "stats"},
             {"frame", report.frame},
             {"picture", std::string(1, report.picture_type)},
             {"qscale", report.qscale},
             {"bits", report.bits},
             {"repeated", report.repeated},
             {"bitrate_target", report.bitrate_target},
             {"session_target", bitrate_target_},
             {"send_bps", link_->send_rate()},
             {"link_bps", link_->link_rate()},
             {"queue_ms", 1000.0 * link_->queue_delay()},
             {"frame_ms", frame_ms},
             {"latency_ms", latency_ms_},
             {"delivery_bps", link_->delivery_rate()},
             {"in_flight", link_->frames_in_flight()},
             {"fps", busy_frame_seconds_ > 0 ? std::min(pipeline_.info.fps, 1.0 / busy_frame_seconds_) : 0.0},
             {"client_bound", link_->congested()},
             {"camera_seq", fixed ? camera_sequence_at(*fixed) : 0},
             {"display_gamma", display_gamma_}};
    if (lightcut) {
      stats["lightcut_ms"] = lightcut->ms;
      if (lightcut->mean_threshold >= 0) stats["mean_threshold"] = lightcut->mean_threshold;
    }
  }
  ++frames_sent_;
  send_(std::string(reinterpret_cast<const char*>(transport_stream.data()), transport_stream.size()), true);
  send_(stats.dump(), false);
}

bool Session::on_ack(int frame) {
  const Clock::time_point now = Clock::now();
  int frames = 0;
  std::int64_t bits = 0;
  {
    std::lock_guard lock(mutex_);
    const int frames_before = link_->frames_in_flight();
    const std::int64_t bits_before = link_->bits_in_flight();
    switch (link_->acknowledged(frame, now)) {
      case LinkEstimator::Ack::refused: return false;
      case LinkEstimator::Ack::duplicate: return true;
      case LinkEstimator::Ack::released: break;
    }
    frames = frames_before - link_->frames_in_flight();
    bits = bits_before - link_->bits_in_flight();
    // End to end: from the frame's start (its camera fixed) to the page showing it.
    if (const auto started = feed_->fixed_at(frame)) latency_ms_ = milliseconds(now - *started);
  }
  channel_->acknowledge(frames, bits);
  return true;
}

void Session::adapt(Clock::time_point now) {
  // At the finest quantiser more bits would only be stuffing.
  link_->update(now, channel_->waited_seconds(), last_qscale_ > kFinestQscale);
  // The encoder spends target / fps bits a frame; at the renderer's own frame rate that is
  // the send rate only when scaled by fps over that rate. What that leaves (the frame rate
  // measured late, the encoder draining or filling its VBV) the correction takes out: the
  // bits sent over the last two seconds against the send rate, a few per cent a look.
  const double nominal = pipeline_.info.fps;
  const double renderer_fps = busy_frame_seconds_ > 0 ? std::min(nominal, 1.0 / busy_frame_seconds_) : nominal;
  while (!sent_bits_.empty() && now - sent_bits_.front().first > kSentWindow) sent_bits_.pop_front();
  if (now - last_correction_ >= kCorrectionInterval && !sent_bits_.empty() &&
      now - sent_bits_.front().first > kSentWindow / 2) {
    last_correction_ = now;
    double sent = 0;
    for (const auto& [at, bits] : sent_bits_) sent += static_cast<double>(bits);
    const double sent_rate = sent / std::chrono::duration<double>(kSentWindow).count();
    const double wanted = std::clamp(link_->send_rate() / std::max(sent_rate, 1.0), 0.95, 1.05);
    // At the finest qscale the encoder cannot spend more: asking more would only stuff.
    if (wanted < 1.0 || last_qscale_ > kFinestQscale) correction_ = std::clamp(correction_ * wanted, 0.25, 4.0);
  }
  bitrate_target_ = std::clamp(link_->send_rate() * nominal / renderer_fps * correction_, kMinimumTarget, kMaximumTarget);
  channel_->set_bitrate_target(bitrate_target_);
  channel_->set_in_flight_limits(link_->max_frames_in_flight(), link_->in_flight_budget());
}

int Session::camera_sequence_at(Clock::time_point fixed) const {
  int sequence = 0;
  for (const auto& [at, seq] : camera_moves_) {
    if (at > fixed) break;
    sequence = seq;
  }
  return sequence;
}

bool Session::within_rate_limit() {
  const Clock::time_point now = Clock::now();
  const double rate = settings_.max_messages_per_second;
  message_tokens_ = std::min(rate, message_tokens_ + rate * std::chrono::duration<double>(now - tokens_at_).count());
  tokens_at_ = now;
  if (message_tokens_ < 1.0) return false;
  message_tokens_ -= 1.0;
  return true;
}

bool Session::handle_message(std::string_view text) {
  auto reject = [&](std::string_view why) {
    // Logged, but not once per message: a flood of bad messages must not flood the log.
    const std::int64_t count = ++malformed_;
    if ((count & (count - 1)) == 0)  // the 1st, 2nd, 4th, 8th, ...
      spdlog::warn("session {}: ignored a client message ({}); {} so far", id_, why, malformed_);
    return false;
  };
  {
    std::lock_guard lock(mutex_);
    if (!within_rate_limit()) return reject("over the rate limit");
  }
  const nlohmann::json message = nlohmann::json::parse(text, nullptr, false);
  if (message.is_discarded() || !message.is_object()) return reject("not a JSON object");
  const auto type = message.find("type");
  if (type == message.end() || !type->is_string()) return reject("no type");
  auto number = [&](const char* key, double fallback, double limit) -> std::optional<double> {
    const auto it = message.find(key);
    if (it == message.end()) return fallback;
    if (!it->is_number()) return std::nullopt;
    const double value = it->get<double>();
    if (!std::isfinite(value) || std::abs(value) > limit) return std::nullopt;
    return value;
  };
  if (*type == "ack") {
    const auto frame = number("frame", -1, kLiveLastFrame);
    if (!frame || *frame < 0) return reject("ack without a frame");
    if (!on_ack(static_cast<int>(*frame))) {
      // An acknowledgement of a frame not sent would lift the client's own pacing limit (and
      // skew the link estimate): refused, and the client told, as often as the log hears it.
      const std::int64_t count = ++refused_acks_;
      if ((count & (count - 1)) == 0)
        send_(nlohmann::json{{"type", "error"},
                             {"fatal", false},
                             {"message", fmt::format("refused an acknowledgement of frame {}, which was not sent",
                                                     static_cast<std::int64_t>(*frame))}}
                  .dump(),
              false);
      return reject("ack of a frame not sent");
    }
    return true;
  }
  if (*type == "camera") {
    const auto op = message.find("op");
    if (op == message.end() || !op->is_string()) return reject("camera without op");
    std::lock_guard lock(mutex_);
    if (*op == "orbit" || *op == "look") {
      const auto yaw = number("yaw", 0, 1.0), pitch = number("pitch", 0, 1.0);
      if (!yaw || !pitch) return reject("camera angles missing or over 1 radian");
      if (*op == "orbit") control_->orbit(static_cast<float>(*yaw), static_cast<float>(*pitch));
      else control_->look(static_cast<float>(*yaw), static_cast<float>(*pitch));
    } else if (*op == "walk") {
      const auto forward = number("forward", 0, 0.25), right = number("right", 0, 0.25), up = number("up", 0, 0.25);
      if (!forward || !right || !up) return reject("walk steps missing or over a quarter of the scene");
      control_->walk(static_cast<float>(*forward), static_cast<float>(*right), static_cast<float>(*up));
    } else {
      return reject("unknown camera op");
    }
    feed_->steer(control_->camera());
    // Timed once the feed has it: a frame fixed after this instant surely includes the move.
    const Clock::time_point steered = Clock::now();
    if (const auto seq = number("seq", 0, kLiveLastFrame); seq && *seq > 0) {
      camera_moves_.emplace_back(steered, static_cast<int>(*seq));
      if (camera_moves_.size() > kCameraMovesKept) camera_moves_.pop_front();
    }
    return true;
  }
  if (*type == "display") {
    const auto gamma = number("gamma", 2.2, 4.0);
    if (!gamma || *gamma < 1.0) return reject("display gamma outside 1..4");
    std::lock_guard lock(mutex_);
    display_gamma_ = *gamma;
    return true;
  }
  return reject("unknown type");
}

}  // namespace r2m::serve

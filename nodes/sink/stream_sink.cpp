// stream_sink: coded pictures -> MPEG-TS bytes handed to a streaming client's session.
//
// Each frame's pictures become whole TS packets (stream_ts.h) delivered through the session's
// StreamChannel as one message: a service the run provides (r2m serve does, per session);
// without one the node fails to start. Before delivering, the node waits until the client has fewer
// than `max_in_flight` frames unacknowledged, and is within the frames and bits in flight its
// server allows from its estimate of the link: a client that cannot keep up slows the
// pipeline down to its pace (and its bandwidth estimate lowers the encoder's target) instead
// of queueing frames without bound. When the client has left, the channel is closed and the
// node ends the run by failing with "the client disconnected", which the framework turns into
// a cancelled, drained graph.
//
// Frames leave at the pipeline's frame rate, not faster: a live stream is watched in real time,
// and a CBR target means bits per second only when frames go out at `fps` (a static scene whose
// nodes are all cached would otherwise send hundreds of frames a second). A sink that falls
// behind by more than half a second restarts its clock instead of bursting to catch up.
//
// | parameter     | type    | default | range  | doc                                            |
// |---------------|---------|---------|--------|------------------------------------------------|
// | max_in_flight | integer | 3       | 1..60  | frames sent but not yet acknowledged before the pipeline waits |
// | realtime      | boolean | true    |        | send at the pipeline's frame rate (false: as fast as rendered) |
//
// Inputs: stream (coded_pictures), bitrate (bitrate, optional: the target the encoder coded
// this frame for, passed on in the report). No outputs (a sink). Counters: bytes, waited_ms.
//
// Example (pipelines/cornell-box-stream.yaml):
//   out: {type: stream_sink, max_in_flight: 6}
//   edges: [encode -> out]
#include <chrono>
#include <optional>
#include <thread>

#include "graph/node.h"
#include "nodes/codec/codec_payloads.h"
#include "nodes/sink/stream_channel.h"
#include "nodes/sink/stream_nodes.h"
#include "nodes/sink/stream_ts.h"

namespace r2m::sink {
namespace {

class StreamSink : public graph::Node {
 public:
  explicit StreamSink(const graph::NodeSetup& setup)
      : channel_(setup.service<StreamChannel>()),
        max_in_flight_(static_cast<int>(setup.parameters.integer("max_in_flight"))),
        realtime_(setup.parameters.boolean("realtime")),
        frame_period_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(1.0 / setup.pipeline->fps))) {
    if (!channel_) throw graph::NodeError("no stream channel was provided: only r2m serve runs a stream_sink");
  }

  void process(graph::Context& context) override {
    const auto stream = context.input<codec::CodedPictures>("stream");
    if (!writer_) writer_.emplace(stream->info);
    std::vector<std::uint8_t> bytes;
    StreamFrameReport report;
    report.frame = context.frame();
    const auto target = context.input<codec::TargetBitrate>("bitrate");
    report.bitrate_target = target ? target->bits_per_second : static_cast<double>(stream->info.bit_rate);
    for (const codec::CodedPicture& picture : stream->pictures) {
      report.frame = picture.display_index;
      writer_->write(picture, bytes);
      report.picture_type = picture.picture_type;
      report.qscale = picture.quantiser_scale;
      report.repeated = report.repeated || picture.repeated;
      report.bits += 8 * static_cast<std::int64_t>(picture.bytes.size());
    }
    const auto before = std::chrono::steady_clock::now();
    if (realtime_) {
      const auto now = std::chrono::steady_clock::now();
      if (next_send_ == std::chrono::steady_clock::time_point{} || now - next_send_ > std::chrono::milliseconds(500))
        next_send_ = now;
      std::this_thread::sleep_until(next_send_);
      next_send_ += frame_period_;
    }
    if (!channel_->wait_for_room(max_in_flight_)) throw graph::NodeError("the client disconnected");
    context.counter("waited_ms", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - before).count());
    context.counter("bytes", static_cast<double>(bytes.size()));
    if (!bytes.empty()) channel_->deliver(std::move(bytes), report);
  }

 private:
  std::shared_ptr<StreamChannel> channel_;
  int max_in_flight_;
  bool realtime_;
  std::chrono::steady_clock::duration frame_period_;
  std::chrono::steady_clock::time_point next_send_{};
  std::optional<TransportStreamWriter> writer_;
};

}  // namespace

const graph::NodeDescriptor& stream_sink_descriptor() {
  static const graph::NodeDescriptor descriptor{
      .type_name = "stream_sink",
      .doc = "coded pictures as MPEG-TS messages to a streaming client, paced by its acknowledgements",
      .inputs = {graph::port<codec::CodedPictures>("stream", "coded pictures in decode order"),
                 graph::optional_port<codec::TargetBitrate>("bitrate", "the target this frame was coded for (for the report)")},
      .parameters = {{.name = "max_in_flight", .kind = graph::ParamKind::integer, .default_value = "3", .min = 1,
                      .max = 60, .doc = "frames sent but not yet acknowledged before the pipeline waits"},
                     {.name = "realtime", .kind = graph::ParamKind::boolean, .default_value = "true",
                      .doc = "send at the pipeline's frame rate; false: as fast as frames are rendered"}},
      .side_effect = true,
      .stateful = true,
      .roles = {graph::Role::stream_sink},
      .create = &graph::create_node<StreamSink>};
  return descriptor;
}

}  // namespace r2m::sink

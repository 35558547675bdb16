#pragma once
// The link to one streaming client, estimated from the page's acknowledgements, and the send
// rate and in-flight budget chosen from it.
//
// A frame is one burst of bits; the page acknowledges it once decoded and shown, so an
// acknowledgement measures delivery end to end, whatever sits between (TCP, a proxy, the
// browser's own network throttling, a slow decoder). The measures, as in Google Congestion
// Control (Holmer et al., draft-ietf-rmcat-gcc) and BBR (Cardwell et al., 2016):
//  - the delivery rate: bits acknowledged per second over the last two seconds (a shorter
//    window swings with every I-picture), but no more than the largest of BBR's delivery
//    rate samples of those seconds (each frame's: what was delivered from the last
//    acknowledgement before it was sent until its own), so that acknowledgements released in a
//    burst are not taken for a fast link;
//  - the link rate: the most the link delivered over the last ten seconds (BBR's windowed
//    maximum). Sending less than the link takes cannot lower it, only time can;
//  - the queueing delay: how much the shortest send-to-acknowledgement time of the last
//    second (and of at least six frames), less each frame's own time at the link rate,
//    exceeds the shortest of the last ten seconds. A burst (an I-picture) delays the frames
//    behind it and drains; only a queue that does not drain raises the minimum (the CoDel
//    criterion).
// The link is congested when that standing queue exceeds `queue_delay_target`, when the
// pipeline was held back for room (the in-flight budget below) a tenth of the time while the
// link delivered less than four fifths of the send rate (the in-flight limit turns what would
// be a growing queue into frames held back, which is how a link slow from the start shows:
// its queueing delay, against a minimum taken with the queue already there, would not), or
// when nothing was acknowledged for a second.
//
// The send rate then falls to 0.85 of the link rate and holds for a second while the queue
// drains: of the most the link carried lately, so that a false verdict (the page's decoding
// held up on a loaded machine, say) cannot lower the rate step by step, which is how an older
// scheme, cutting 30 % per look, fell to its floor on a 200 kbit/s link. A verdict again
// within three seconds of a decrease, with the queue no shorter and less delivered than the
// link rate, means the link is slower now: the link rate becomes what it delivers now. Without congestion the rate rises, by 10 % a look (four looks a second),
// or by 2 % within 15 % of the link rate, so it settles close to it; never beyond one and a
// half times what is delivered, so a client that is not taking the bits does not make the
// target run away, and not while the pipeline is held back.
//
// Latency is bounded by the in-flight budget: no more than `max_frames_in_flight` frames, nor
// more bits than a round trip plus `latency_budget` seconds at the send (or link) rate and the
// largest frame of the last two seconds (always one frame), may be unacknowledged. Past it the
// pipeline waits: frames that could not be sent soon are not rendered, rather than queued in
// the socket. After a decrease the smaller budget also drains what queued before.
#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <string_view>

namespace r2m::serve {

struct LinkSettings {
  double initial_rate = 2e6;     // bit/s until the first measurements
  double min_rate = 5e4;
  double max_rate = 1.2e7;
  double queue_delay_target = 0.1;   // s of standing queue that counts as congestion
  double latency_budget = 0.25;      // s at the send rate that may be in flight beyond a round trip
  int max_frames_in_flight = 6;
};

class LinkEstimator {
 public:
  using Clock = std::chrono::steady_clock;

  explicit LinkEstimator(const LinkSettings& settings);

  void sent(int frame, std::int64_t bits, Clock::time_point now);
  enum class Ack { released, duplicate, refused };
  // An acknowledgement covers every earlier frame too (the page may drop one it could not
  // decode). One for a frame never sent is refused and changes nothing.
  Ack acknowledged(int frame, Clock::time_point now);

  // Once per frame: decides the send rate (at most every quarter second). `held_back_seconds`
  // is the pipeline's total time waiting for room so far; `more_useful` is false when the
  // encoder could not spend more bits (its finest qscale), so a higher rate buys nothing.
  void update(Clock::time_point now, double held_back_seconds, bool more_useful);

  double send_rate() const { return rate_; }
  double delivery_rate() const { return delivery_rate_; }
  double link_rate() const { return link_rate_; }     // 0: never seen congested
  double queue_delay() const { return queue_delay_; }  // s
  bool congested() const { return congested_; }
  std::int64_t bits_in_flight() const { return bits_in_flight_; }
  int frames_in_flight() const { return static_cast<int>(in_flight_.size()); }
  std::int64_t in_flight_budget() const;  // bits
  int max_frames_in_flight() const { return settings_.max_frames_in_flight; }
  // Send to acknowledgement of the last frame acknowledged, s.
  double last_round_trip() const { return last_round_trip_; }

 private:
  struct InFlight {
    int frame;
    std::int64_t bits;
    Clock::time_point at;
    std::int64_t delivered_before;   // bits acknowledged when it was sent
    Clock::time_point delivered_at;  // when the interval of delivery it belongs to began
  };
  void measure(Clock::time_point now);

  LinkSettings settings_;
  double rate_;
  double delivery_rate_ = 0, link_rate_ = 0, queue_delay_ = 0, last_round_trip_ = 0;
  double queue_at_decrease_ = 0;   // s: the queueing delay the last decrease found
  double base_round_trip_ = 0.05;  // s; the shortest of the last ten seconds once measured
  bool congested_ = false;
  std::deque<InFlight> in_flight_;
  std::int64_t bits_in_flight_ = 0;
  std::optional<int> last_sent_;
  int last_acknowledged_ = -1;
  std::deque<std::pair<Clock::time_point, std::int64_t>> acknowledged_bits_;  // the last second's
  std::deque<std::pair<Clock::time_point, double>> round_trips_;  // the last ten seconds', less each frame's own time
  std::deque<std::pair<Clock::time_point, double>> delivered_;    // delivery rate at each look of kLinkWindow
  std::deque<std::pair<Clock::time_point, std::int64_t>> recent_frames_;  // bits of the frames sent lately
  std::deque<std::pair<Clock::time_point, double>> rate_samples_;  // BBR delivery rate samples of kDeliveryWindow
  std::int64_t total_delivered_ = 0;
  Clock::time_point delivered_at_{};
  std::int64_t largest_frame_ = 0;
  Clock::time_point first_ack_{}, last_look_{}, last_decrease_{};
  double held_back_at_last_look_ = 0;
  bool looked_ = false;
};

}  // namespace r2m::serve

#pragma once
// The link to one streaming client, estimated from the page's acknowledgements, and the send
// rate and in-flight budget chosen from it.
//
// A frame is one burst of bits; the page acknowledges it once decoded and shown, so an
// acknowledgement measures delivery end to end, whatever sits between (TCP, a proxy, the
// browser's own network throttling, a slow decoder). Two measures, as in Google Congestion
// Control (Holmer et al., draft-ietf-rmcat-gcc) and BBR (Cardwell et al., 2016):
//  - the delivery rate: bits acknowledged per second over the last second. While the link is
//    the bottleneck (a queue stands in front of it) this is the link's rate;
//  - the queueing delay: how much the shortest send-to-acknowledgement time of the last half
//    second exceeds the shortest of the last ten seconds. A burst (an I-picture) delays the
//    frames behind it and drains; only a queue that does not drain raises the minimum (the
//    CoDel criterion), so I-pictures alone are not mistaken for congestion.
// The link is congested when that standing queue exceeds `queue_delay_target`, or when the
// pipeline was held back for room (the in-flight budget below) a tenth of the time while the
// link delivered less than nine tenths of the send rate: the budget holds a round trip and a
// quarter second at the send rate, so only a link (or a client) slower than that rate fills
// it for long, and the in-flight limit turns what would have been a growing queue into frames
// held back. That is how a link slow from the start shows, which the queueing delay, measured
// against a minimum taken with the queue already there, would not.
//
// The send rate then falls to 0.85 of the delivery rate — of what the link did carry, not of
// the rate before — and holds for a second while the queue drains. Repeated verdicts during
// the drain cannot compound (the rate is the lower of itself and 0.85 of a delivery rate
// that stays the link's as long as it is saturated), which is what kept an older scheme that
// cut by 30 % per look from falling to its floor on a 200 kbit/s link. Without congestion the
// rate rises, by 10 % a look (four looks a second) while below the rate last seen congested,
// and by 2 % a look near it, so it settles close to the link rate; and never beyond one and a
// half times what is delivered, so a client that is not taking the bits does not make the
// target run away.
//
// Latency is bounded by the in-flight budget: no more than `max_frames_in_flight` frames, nor
// more bits than a round trip plus `latency_budget` seconds at the send rate (but always one
// frame), may be unacknowledged. Past it the pipeline waits: frames that could not be sent
// soon are not rendered, rather than queued in the socket. After a decrease the smaller
// budget also drains what queued before.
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
  double queue_delay_target = 0.06;  // s of standing queue that counts as congestion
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
  };
  void measure(Clock::time_point now);

  LinkSettings settings_;
  double rate_;
  double delivery_rate_ = 0, link_rate_ = 0, queue_delay_ = 0, last_round_trip_ = 0;
  double base_round_trip_ = 0.05;  // s; the shortest of the last ten seconds once measured
  bool congested_ = false;
  std::deque<InFlight> in_flight_;
  std::int64_t bits_in_flight_ = 0;
  std::optional<int> last_sent_;
  int last_acknowledged_ = -1;
  std::deque<std::pair<Clock::time_point, std::int64_t>> acknowledged_bits_;  // the last second's
  std::deque<std::pair<Clock::time_point, double>> round_trips_;              // the last ten seconds'
  Clock::time_point first_ack_{}, last_look_{}, last_decrease_{};
  double held_back_at_last_look_ = 0;
  bool looked_ = false;
};

}  // namespace r2m::serve

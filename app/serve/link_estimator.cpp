#include "app/serve/link_estimator.h"

#include <algorithm>
#include <limits>

namespace r2m::serve {
namespace {

using Seconds = std::chrono::duration<double>;
constexpr auto kLookInterval = std::chrono::milliseconds(250);
constexpr auto kDeliveryWindow = std::chrono::seconds(2);
// The standing queue is the shortest delay of the last second (and of at least this many
// frames): a renderer at 6 frames/s has few in half a second, and the page's decoding on a
// loaded machine adds tens of milliseconds to one frame or another.
constexpr auto kStandingQueueWindow = std::chrono::seconds(1);
constexpr std::size_t kStandingQueueFrames = 6;
constexpr auto kBaseWindow = std::chrono::seconds(10);
// The link rate is the most that was delivered over this long: sending less than the link
// takes (app-limited, BBR's term) cannot lower it, only time can.
constexpr auto kLinkWindow = std::chrono::seconds(10);
// A second verdict this soon after a decrease means the link rate itself is lower now.
constexpr auto kPersisting = std::chrono::seconds(3);
// After a decrease the queue it found drains at 15 % of the link rate: a 150 ms queue takes
// a second, during which the verdict would only repeat what caused the decrease.
constexpr auto kHoldAfterDecrease = std::chrono::seconds(1);
// No acknowledgement for this long with frames in flight: the client is stalled.
constexpr auto kStall = std::chrono::seconds(1);
constexpr double kDecrease = 0.85;
constexpr double kFastIncrease = 1.10, kSlowIncrease = 1.02;
constexpr double kHeldBackFraction = 0.1;
constexpr double kSaturatedDelivery = 0.8;
constexpr auto kLargestFrameWindow = std::chrono::seconds(2);

double seconds(LinkEstimator::Clock::duration d) { return Seconds(d).count(); }

}  // namespace

LinkEstimator::LinkEstimator(const LinkSettings& settings) : settings_(settings), rate_(settings.initial_rate) {}

void LinkEstimator::sent(int frame, std::int64_t bits, Clock::time_point now) {
  // A frame sent to an idle link starts a new interval of delivery (BBR's rule).
  if (in_flight_.empty()) delivered_at_ = now;
  in_flight_.push_back({frame, bits, now, total_delivered_, delivered_at_});
  recent_frames_.emplace_back(now, bits);
  while (now - recent_frames_.front().first > kLargestFrameWindow) recent_frames_.pop_front();
  largest_frame_ = 0;
  for (const auto& [at, b] : recent_frames_) largest_frame_ = std::max(largest_frame_, b);
  bits_in_flight_ += bits;
  last_sent_ = frame;
}

LinkEstimator::Ack LinkEstimator::acknowledged(int frame, Clock::time_point now) {
  if (!last_sent_ || frame > *last_sent_) return Ack::refused;
  if (frame <= last_acknowledged_) return Ack::duplicate;
  while (!in_flight_.empty() && in_flight_.front().frame <= frame) {
    const InFlight& done = in_flight_.front();
    acknowledged_bits_.emplace_back(now, done.bits);
    bits_in_flight_ -= done.bits;
    total_delivered_ += done.bits;
    if (done.frame == frame) {
      // BBR's delivery rate sample: what was delivered from the last acknowledgement before
      // this frame was sent until its own. Acknowledgements that arrive in a burst (a queue
      // released at once) count over the time their frames took, not over the burst.
      const double interval = seconds(now - done.delivered_at);
      if (interval > 0)
        rate_samples_.emplace_back(now, static_cast<double>(total_delivered_ - done.delivered_before) / interval);
      last_round_trip_ = seconds(now - done.at);
      // Less the frame's own time on the link: an I-picture takes longer without a queue.
      const double own = link_rate_ > 0 ? static_cast<double>(done.bits) / link_rate_ : 0.0;
      round_trips_.emplace_back(now, std::max(0.0, last_round_trip_ - own));
    }
    in_flight_.pop_front();
  }
  last_acknowledged_ = frame;
  delivered_at_ = now;
  if (first_ack_ == Clock::time_point{}) first_ack_ = now;
  return Ack::released;
}

void LinkEstimator::measure(Clock::time_point now) {
  while (!acknowledged_bits_.empty() && now - acknowledged_bits_.front().first > kDeliveryWindow)
    acknowledged_bits_.pop_front();
  std::int64_t bits = 0;
  for (const auto& [at, b] : acknowledged_bits_) bits += b;
  delivery_rate_ = 0;
  if (first_ack_ != Clock::time_point{}) {
    // A young session has acknowledged for less than the window.
    const double window = std::clamp(seconds(now - first_ack_), 0.25, seconds(kDeliveryWindow));
    delivery_rate_ = static_cast<double>(bits) / window;
  }
  // A burst of acknowledgements makes the window's count exceed what the link did: no more
  // than the largest of the window's delivery rate samples.
  while (!rate_samples_.empty() && now - rate_samples_.front().first > kDeliveryWindow) rate_samples_.pop_front();
  if (!rate_samples_.empty()) {
    double largest = 0;
    for (const auto& [at, rate] : rate_samples_) largest = std::max(largest, rate);
    delivery_rate_ = std::min(delivery_rate_, largest);
  }

  while (!round_trips_.empty() && now - round_trips_.front().first > kBaseWindow) round_trips_.pop_front();
  double base = std::numeric_limits<double>::infinity(), recent = base;
  std::size_t counted = 0;
  for (auto it = round_trips_.rbegin(); it != round_trips_.rend(); ++it) {
    base = std::min(base, it->second);
    if (now - it->first <= kStandingQueueWindow || counted < kStandingQueueFrames) {
      recent = std::min(recent, it->second);
      ++counted;
    }
  }
  // Without an acknowledgement in the window, the oldest frame in flight has taken at least its
  // age: a link that stopped delivering shows as a growing queue, not as no measurement.
  constexpr double kNone = std::numeric_limits<double>::infinity();
  if (recent == kNone && !in_flight_.empty()) recent = seconds(now - in_flight_.front().at);
  queue_delay_ = base == kNone || recent == kNone ? 0.0 : std::max(0.0, recent - base);
  if (base != kNone) base_round_trip_ = base;
}

void LinkEstimator::update(Clock::time_point now, double held_back_seconds, bool more_useful) {
  if (!looked_) {
    looked_ = true;
    last_look_ = now;
    held_back_at_last_look_ = held_back_seconds;
    return;
  }
  if (now - last_look_ < kLookInterval) return;
  const double interval = seconds(now - last_look_);
  const double held_fraction = (held_back_seconds - held_back_at_last_look_) / interval;
  last_look_ = now;
  held_back_at_last_look_ = held_back_seconds;
  measure(now);

  const bool measured = first_ack_ != Clock::time_point{} && now - first_ack_ >= kStandingQueueWindow;
  if (measured) {
    delivered_.emplace_back(now, delivery_rate_);
    while (now - delivered_.front().first > kLinkWindow) delivered_.pop_front();
    link_rate_ = 0;
    for (const auto& [at, rate] : delivered_) link_rate_ = std::max(link_rate_, rate);
  }
  const bool stalled = !in_flight_.empty() && now - in_flight_.front().at > kStall;
  // Held back for room while the link delivers clearly less than is sent: the budget holds a
  // round trip and a quarter second at the send rate besides the largest recent frame, so only
  // a link (or a client) slower than that rate fills it for long. The in-flight limit turns
  // what would have been a growing queue into frames held back, which is how a link slow
  // from the start shows: its queueing delay, against a minimum taken with the queue
  // already there, would not.
  const bool held_back = held_fraction > kHeldBackFraction;
  const bool saturated = held_back && delivery_rate_ < kSaturatedDelivery * rate_;
  congested_ = stalled || (measured && (queue_delay_ > settings_.queue_delay_target || saturated));
  const bool holding = last_decrease_ != Clock::time_point{} && now - last_decrease_ < kHoldAfterDecrease;
  if (congested_ && !holding) {
    // Below the link's rate, so the queue drains; of the most the link carried lately, so that
    // a false verdict (the page's decoding held up, say) does not lower the rate step by
    // step. Congestion again soon after, with the queue no shorter and the link delivering
    // clearly less than it did, means the link is slower now: its rate is what it delivers
    // now. A queue that is draining only needs time.
    const bool persisting = last_decrease_ != Clock::time_point{} && now - last_decrease_ < kPersisting &&
                            queue_delay_ >= 0.75 * queue_at_decrease_ && delivery_rate_ < 0.9 * link_rate_;
    if (persisting || stalled) {
      delivered_.clear();
      delivered_.emplace_back(now, delivery_rate_);
      link_rate_ = delivery_rate_;
    }
    rate_ = std::min(rate_, kDecrease * std::max(link_rate_, delivery_rate_));
    last_decrease_ = now;
    queue_at_decrease_ = queue_delay_;
  } else if (!congested_ && !holding && more_useful && !held_back) {
    const bool near_link = link_rate_ > 0 && rate_ >= 0.85 * link_rate_ && rate_ <= 1.15 * link_rate_;
    rate_ *= near_link ? kSlowIncrease : kFastIncrease;
    if (measured) rate_ = std::min(rate_, 1.5 * delivery_rate_ + settings_.min_rate);
  }
  rate_ = std::clamp(rate_, settings_.min_rate, settings_.max_rate);
}

std::int64_t LinkEstimator::in_flight_budget() const {
  // A round trip's bits keep the link busy; latency_budget more may queue, beside the largest
  // recent frame (an I-picture), which the link takes whole before the next.
  return static_cast<std::int64_t>(std::max(rate_, link_rate_) * (base_round_trip_ + settings_.latency_budget)) +
         largest_frame_;
}

}  // namespace r2m::serve

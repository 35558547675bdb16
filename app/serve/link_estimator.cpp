#include "app/serve/link_estimator.h"

#include <algorithm>
#include <limits>

namespace r2m::serve {
namespace {

using Seconds = std::chrono::duration<double>;
constexpr auto kLookInterval = std::chrono::milliseconds(250);
constexpr auto kDeliveryWindow = std::chrono::seconds(1);
constexpr auto kStandingQueueWindow = std::chrono::milliseconds(500);
constexpr auto kBaseWindow = std::chrono::seconds(10);
// After a decrease the queue it found drains at 15 % of the link rate: a 150 ms queue takes
// a second, during which the verdict would only repeat what caused the decrease.
constexpr auto kHoldAfterDecrease = std::chrono::seconds(1);
// No acknowledgement for this long with frames in flight: the client is stalled.
constexpr auto kStall = std::chrono::seconds(1);
constexpr double kDecrease = 0.85;
constexpr double kFastIncrease = 1.10, kSlowIncrease = 1.02;
constexpr double kHeldBackFraction = 0.1;
constexpr double kSaturatedDelivery = 0.9;

double seconds(LinkEstimator::Clock::duration d) { return Seconds(d).count(); }

}  // namespace

LinkEstimator::LinkEstimator(const LinkSettings& settings) : settings_(settings), rate_(settings.initial_rate) {}

void LinkEstimator::sent(int frame, std::int64_t bits, Clock::time_point now) {
  in_flight_.push_back({frame, bits, now});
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
    if (done.frame == frame) {
      last_round_trip_ = seconds(now - done.at);
      round_trips_.emplace_back(now, last_round_trip_);
    }
    in_flight_.pop_front();
  }
  last_acknowledged_ = frame;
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

  while (!round_trips_.empty() && now - round_trips_.front().first > kBaseWindow) round_trips_.pop_front();
  double base = std::numeric_limits<double>::infinity(), recent = base;
  for (const auto& [at, round_trip] : round_trips_) {
    base = std::min(base, round_trip);
    if (now - at <= kStandingQueueWindow) recent = std::min(recent, round_trip);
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
  const bool stalled = !in_flight_.empty() && now - in_flight_.front().at > kStall;
  // Held back for room while the link delivers clearly less than is sent: the budget is a
  // round trip and a quarter second at the send rate, so only a link (or a client) slower than
  // that rate fills it for long. A burst held back while the rest is delivered is no such sign.
  const bool held_back = held_fraction > kHeldBackFraction;
  const bool saturated = held_back && delivery_rate_ < kSaturatedDelivery * rate_;
  congested_ = stalled || (measured && (queue_delay_ > settings_.queue_delay_target || saturated));
  const bool holding = last_decrease_ != Clock::time_point{} && now - last_decrease_ < kHoldAfterDecrease;
  if (congested_) {
    link_rate_ = delivery_rate_;
    if (!holding) {
      rate_ = std::min(rate_, kDecrease * delivery_rate_);
      last_decrease_ = now;
    }
  } else if (!holding && more_useful && !held_back) {
    const bool near_link = link_rate_ > 0 && rate_ >= 0.9 * link_rate_ && rate_ <= 1.2 * link_rate_;
    rate_ *= near_link ? kSlowIncrease : kFastIncrease;
    if (measured) rate_ = std::min(rate_, 1.5 * delivery_rate_ + settings_.min_rate);
  }
  rate_ = std::clamp(rate_, settings_.min_rate, settings_.max_rate);
}

std::int64_t LinkEstimator::in_flight_budget() const {
  // A round trip's bits at the send rate keep the link busy; latency_budget more may queue.
  return static_cast<std::int64_t>(rate_ * (base_round_trip_ + settings_.latency_budget));
}

}  // namespace r2m::serve

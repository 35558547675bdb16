// The link estimator against a simulated client: a FIFO bottleneck of a given rate with a
// propagation delay, a page that acknowledges each frame as it arrives, and a sender that
// codes frames of send_rate / fps bits (I-pictures four times a P-picture's, GOPs of 15) at
// 30 frames/s while the in-flight budget allows, holding the frame back (not rendering it)
// otherwise.
#include "app/serve/link_estimator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

namespace r2m::serve {
namespace {

using Clock = LinkEstimator::Clock;
using std::chrono::duration_cast;

struct Simulation {
  std::function<double(double)> link_rate;  // bit/s at time t (s)
  double propagation = 0.02;                // s each way
  double fps = 30;
  double duration = 60;
  double intra_weight = 4;                  // an I-picture's bits in P-pictures'
  double jitter = 0;                        // s: up to this much more before an acknowledgement (a busy page)

  struct Sample {
    double t, send_rate, delivered, queue_wait;
    bool held;
  };
  std::vector<Sample> samples;  // one per frame slot
  int refused = 0;

  void run(LinkEstimator& link) {
    const Clock::time_point origin{};
    auto at = [&](double t) { return origin + duration_cast<Clock::duration>(std::chrono::duration<double>(t)); };
    struct Pending {
      int frame;
      double ack_at, queue_wait;
      std::int64_t bits;
    };
    std::vector<Pending> pending;
    double link_free = 0, held_back = 0, last_ack = 0;
    std::uint32_t noise = 12345;
    int frame = 0, slot = 0;
    std::vector<std::pair<double, std::int64_t>> delivered;  // ack time, bits
    for (double t = 0; t < duration; t += 1.0 / fps, ++slot) {
      // Acknowledgements that arrived before this slot, in order.
      std::sort(pending.begin(), pending.end(), [](const Pending& a, const Pending& b) { return a.ack_at < b.ack_at; });
      while (!pending.empty() && pending.front().ack_at <= t) {
        EXPECT_EQ(link.acknowledged(pending.front().frame, at(pending.front().ack_at)), LinkEstimator::Ack::released);
        delivered.emplace_back(pending.front().ack_at, pending.front().bits);
        pending.erase(pending.begin());
      }
      link.update(at(t), held_back, true);
      const bool room = link.frames_in_flight() == 0 ||
                        (link.frames_in_flight() < link.max_frames_in_flight() && link.bits_in_flight() < link.in_flight_budget());
      double queue_wait = 0;
      if (room) {
        const bool intra = frame % 15 == 0;
        // A GOP of one I-picture and 14 P-pictures spends 15 frames' worth.
        const double unit = link.send_rate() / fps * 15.0 / (14.0 + intra_weight);
        const auto bits = static_cast<std::int64_t>(intra ? intra_weight * unit : unit);
        link.sent(frame, bits, at(t));
        const double arrives = t + propagation;
        const double start = std::max(arrives, link_free);
        queue_wait = start - arrives;
        link_free = start + static_cast<double>(bits) / link_rate(start);
        noise = noise * 1664525u + 1013904223u;
        const double delay = jitter * static_cast<double>(noise >> 8) / static_cast<double>(1u << 24);
        // The page acknowledges in order.
        last_ack = std::max(last_ack, link_free + propagation + 0.003 + delay);
        pending.push_back({frame, last_ack, queue_wait, bits});
        ++frame;
      } else {
        held_back += 1.0 / fps;
      }
      double recent = 0;
      for (const auto& [when, bits] : delivered)
        if (when > t - 1.0) recent += static_cast<double>(bits);
      samples.push_back({t, link.send_rate(), recent, queue_wait, !room});
    }
  }

  // Mean over [from, to) of a field.
  double mean(double from, double to, double Sample::*field) const {
    double sum = 0;
    int n = 0;
    for (const Sample& s : samples)
      if (s.t >= from && s.t < to) {
        sum += s.*field;
        ++n;
      }
    return n ? sum / n : 0;
  }
  double highest(double from, double to, double Sample::*field) const {
    double high = 0;
    for (const Sample& s : samples)
      if (s.t >= from && s.t < to) high = std::max(high, s.*field);
    return high;
  }
  double lowest(double from, double to, double Sample::*field) const {
    double low = 1e300;
    for (const Sample& s : samples)
      if (s.t >= from && s.t < to) low = std::min(low, s.*field);
    return low;
  }
  double frames_per_second(double from, double to) const {
    int sent = 0;
    for (const Sample& s : samples) sent += s.t >= from && s.t < to && !s.held;
    return sent / (to - from);
  }
};

LinkSettings settings_at(double initial) {
  LinkSettings settings;
  settings.initial_rate = initial;
  return settings;
}

TEST(LinkEstimator, HoldsASlowLinkNearItsRateWithoutCollapsing) {
  // I-pictures of 4 and of 8 P-pictures' bits (a slew-limited qscale makes them large).
  for (double intra_weight : {4.0, 8.0}) {
    SCOPED_TRACE(intra_weight);
    Simulation simulation;
    simulation.intra_weight = intra_weight;
    simulation.link_rate = [](double) { return 200e3; };
    LinkEstimator link(settings_at(500e3));
    simulation.run(link);
    const double delivered = simulation.mean(10, 60, &Simulation::Sample::delivered);
    EXPECT_GE(delivered, 0.8 * 200e3) << "the link is used";
    EXPECT_LE(delivered, 1.01 * 200e3);
    EXPECT_GE(simulation.lowest(10, 60, &Simulation::Sample::send_rate), 0.6 * 200e3) << "the target does not collapse";
    EXPECT_LE(simulation.highest(10, 60, &Simulation::Sample::send_rate), 1.4 * 200e3) << "a probe above the link";
    EXPECT_LE(simulation.highest(10, 60, &Simulation::Sample::queue_wait), 0.35) << "the queue stays short";
    EXPECT_GE(simulation.frames_per_second(10, 60), 25.0) << "frames are rarely held back";
  }
}

// What a loaded machine looks like: a renderer at 8 frames/s, large I-pictures, and a page
// whose acknowledgements come up to 80 ms late at random.
TEST(LinkEstimator, HoldsASlowLinkThroughNoisyAcknowledgementsFromASlowRenderer) {
  Simulation simulation;
  simulation.fps = 8;
  simulation.intra_weight = 8;
  simulation.jitter = 0.08;
  simulation.link_rate = [](double) { return 200e3; };
  LinkEstimator link(settings_at(600e3));
  simulation.run(link);
  EXPECT_GE(simulation.mean(15, 60, &Simulation::Sample::delivered), 0.75 * 200e3) << "the link is used";
  EXPECT_GE(simulation.lowest(15, 60, &Simulation::Sample::send_rate), 0.5 * 200e3) << "the target does not collapse";
  EXPECT_LE(simulation.highest(15, 60, &Simulation::Sample::queue_wait), 1.0) << "an I-picture alone takes 0.6 s here";
  EXPECT_GE(simulation.frames_per_second(15, 60), 7.0);
}

TEST(LinkEstimator, FollowsTheLinkDownAndBackUp) {
  Simulation simulation;
  simulation.duration = 70;
  simulation.link_rate = [](double t) { return t >= 20 && t < 40 ? 200e3 : 3e6; };
  LinkEstimator link(settings_at(500e3));
  simulation.run(link);
  EXPECT_GE(simulation.mean(10, 20, &Simulation::Sample::send_rate), 1.5e6) << "it climbs on a fast link";
  // Within seven seconds of the drop the rate is the slow link's.
  EXPECT_LE(simulation.highest(27, 40, &Simulation::Sample::send_rate), 1.4 * 200e3);
  EXPECT_GE(simulation.mean(25, 40, &Simulation::Sample::delivered), 0.75 * 200e3);
  EXPECT_LE(simulation.highest(25, 40, &Simulation::Sample::queue_wait), 0.35);
  // And within ten of the recovery it is well above it again.
  EXPECT_GE(simulation.mean(50, 70, &Simulation::Sample::send_rate), 1e6);
}

TEST(LinkEstimator, RefusesAcknowledgementsOfFramesNotSent) {
  LinkEstimator link(settings_at(1e6));
  const Clock::time_point t{};
  EXPECT_EQ(link.acknowledged(0, t), LinkEstimator::Ack::refused) << "nothing was sent";
  link.sent(0, 1000, t);
  link.sent(1, 1000, t);
  link.sent(2, 1000, t);
  EXPECT_EQ(link.acknowledged(1000000000, t), LinkEstimator::Ack::refused);
  EXPECT_EQ(link.acknowledged(3, t), LinkEstimator::Ack::refused);
  EXPECT_EQ(link.frames_in_flight(), 3) << "a refused acknowledgement frees nothing";
  EXPECT_EQ(link.acknowledged(1, t), LinkEstimator::Ack::released) << "covers frame 0 too";
  EXPECT_EQ(link.frames_in_flight(), 1);
  EXPECT_EQ(link.bits_in_flight(), 1000);
  EXPECT_EQ(link.acknowledged(0, t), LinkEstimator::Ack::duplicate);
  EXPECT_EQ(link.acknowledged(2, t), LinkEstimator::Ack::released);
  EXPECT_EQ(link.frames_in_flight(), 0);
}

TEST(LinkEstimator, AStalledClientBringsTheRateDown) {
  LinkEstimator link(settings_at(1e6));
  Clock::time_point t{};
  link.update(t, 0, true);
  for (int frame = 0; frame < 30; ++frame) {
    link.sent(frame, 30000, t);
    t += std::chrono::milliseconds(33);
    link.acknowledged(frame, t);
    link.update(t, 0, true);
  }
  const double before = link.send_rate();
  link.sent(30, 30000, t);
  for (int i = 0; i < 100; ++i) {
    t += std::chrono::milliseconds(33);
    link.update(t, 0.033 * i, true);
  }
  EXPECT_TRUE(link.congested());
  EXPECT_LT(link.send_rate(), 0.5 * before);
}

}  // namespace
}  // namespace r2m::serve

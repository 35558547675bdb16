#include "nodes/codec/rate_control.h"

#include <algorithm>
#include <cmath>

#include "nodes/codec/quantiser.h"

namespace r2m::codec {

namespace {
constexpr double kPWeight = 1.0;   // TM5 K_p
constexpr double kBWeight = 1.4;   // TM5 K_b
constexpr double kInitialFullness = 0.8;  // of the buffer, when the first picture is decoded
}  // namespace

RateController::RateController(const RateControlSetup& s)
    : frame_rate_(s.frame_rate),
      bit_rate_(s.bit_rate),
      buffer_bits_(static_cast<double>(s.vbv_buffer_bits)),
      gop_size_(s.gop_size),
      anchor_distance_(s.anchor_distance),
      nonlinear_(s.nonlinear_qscale),
      min_qscale_(s.min_qscale),
      max_qscale_(s.max_qscale),
      max_qscale_step_(s.max_qscale_step),
      // TM5's initial complexities (its Q is the 1..31 code, ours the quantiser_scale).
      complexity_i_(2.0 * 160.0 * s.bit_rate / 115.0),
      complexity_p_(2.0 * 60.0 * s.bit_rate / 115.0),
      complexity_b_(2.0 * 42.0 * s.bit_rate / 115.0),
      fullness_before_removal_(kInitialFullness * s.vbv_buffer_bits) {}

int RateController::snap(double quantiser_scale) const {
  const int code = nearest_quantiser_scale_code(quantiser_scale, nonlinear_);
  int snapped = quantiser_scale_from_code(code, nonlinear_);
  const int low = quantiser_scale_from_code(nearest_quantiser_scale_code(min_qscale_, nonlinear_), nonlinear_);
  const int high = quantiser_scale_from_code(nearest_quantiser_scale_code(max_qscale_, nonlinear_), nonlinear_);
  return std::clamp(snapped, low, high);
}

int RateController::choose_qscale(char type) const {
  // Remaining pictures of each type in the current GOP (a new GOP starts when none are left).
  double remaining = remaining_gop_bits_;
  int np = remaining_p_, nb = remaining_b_;
  if (pictures_in_gop_ == 0) {
    remaining = gop_budget();
    const int anchors = (gop_size_ + anchor_distance_ - 1) / anchor_distance_;
    np = anchors - 1;
    nb = gop_size_ - anchors;
  }
  remaining = std::max(remaining, frame_bits());
  const double floor_bits = bit_rate_ / (8.0 * frame_rate_);
  double target;
  if (type == 'I') {
    target = remaining / (1.0 + np * complexity_p_ / (complexity_i_ * kPWeight) +
                          nb * complexity_b_ / (complexity_i_ * kBWeight));
  } else if (type == 'P') {
    target = remaining / (np + nb * kPWeight * complexity_b_ / (kBWeight * complexity_p_));
  } else {
    target = remaining / (nb + np * kBWeight * complexity_p_ / (kPWeight * complexity_b_));
  }
  target = std::max(target, floor_bits);
  // Lean toward the buffer's middle: spend more when it is full, less when it runs low, and
  // never plan for more than half of what the decoder will hold.
  const double level = fullness_before_removal_ / buffer_bits_;
  target *= std::clamp(1.0 + 0.5 * (level - 0.5), 0.75, 1.25);
  target = std::min(target, 0.5 * fullness_before_removal_);
  const double complexity = type == 'I' ? complexity_i_ : type == 'P' ? complexity_p_ : complexity_b_;
  return slew_limited(snap(complexity / std::max(target, 1.0)));
}

int RateController::slew_limited(int quantiser_scale) const {
  if (max_qscale_step_ <= 0 || last_code_ == 0) return quantiser_scale;
  const int code = nearest_quantiser_scale_code(quantiser_scale, nonlinear_);
  const int limited = std::clamp(code, std::max(1, last_code_ - max_qscale_step_), std::min(31, last_code_ + max_qscale_step_));
  if (limited == code) return quantiser_scale;
  return snap(quantiser_scale_from_code(limited, nonlinear_));
}

std::int64_t RateController::minimum_picture_bits() const {
  const double needed = fullness_before_removal_ + frame_bits() - buffer_bits_;
  return needed > 0 ? static_cast<std::int64_t>(std::ceil(needed)) : 0;
}

int RateController::coarser_qscale(int quantiser_scale) const {
  const int code = nearest_quantiser_scale_code(quantiser_scale, nonlinear_);
  int coarser = std::min(31, std::max(code + 1, code * 3 / 2));
  // With the step limit the re-code stays within it too: a picture with less coded (or a
  // repeat) is the lesser evil for a live stream than a qscale that jumps.
  if (max_qscale_step_ > 0 && last_code_ > 0) coarser = std::min(coarser, std::max(code, last_code_ + max_qscale_step_));
  return std::max(quantiser_scale, snap(quantiser_scale_from_code(coarser, nonlinear_)));
}

void RateController::picture_coded(char type, std::int64_t bits, double mean_qscale, std::int64_t stuffing) {
  // With the step limit (a live stream) stuffing is no part of the content's complexity: a
  // target near the VBV's size stuffs every picture, and counting the zeros made TM5 choose
  // ever coarser qscales for pictures that were mostly zeros (qscale 54 at 7 Mbit/s on 256x256).
  const std::int64_t content = max_qscale_step_ > 0 ? bits - stuffing : bits;
  const double measured = static_cast<double>(content) * mean_qscale;
  double& complexity = type == 'I' ? complexity_i_ : type == 'P' ? complexity_p_ : complexity_b_;
  bool& seen = type == 'I' ? seen_i_ : type == 'P' ? seen_p_ : seen_b_;
  // TM5 takes each picture's complexity as the next one's. Where bits fall steeply with the
  // qscale (few coefficients left), one picture coded finer than needed makes the next
  // coarser and back, a two-picture cycle that a step limit only slows; with the step limit
  // (a live stream) the complexity is the geometric mean of the old and the new instead.
  complexity = max_qscale_step_ > 0 && seen ? std::sqrt(complexity * std::max(measured, 1.0)) : measured;
  seen = true;
  last_code_ = nearest_quantiser_scale_code(mean_qscale, nonlinear_);
  advance_gop(type, bits);
  remove_from_buffer(bits);
}

void RateController::picture_repeated(char slot_type, std::int64_t bits) {
  if (slot_type != 'I') advance_gop(slot_type, bits);
  remove_from_buffer(bits);
}

void RateController::advance_gop(char type, std::int64_t bits) {
  if (pictures_in_gop_ == 0) {
    remaining_gop_bits_ = gop_budget();
    const int anchors = (gop_size_ + anchor_distance_ - 1) / anchor_distance_;
    remaining_p_ = anchors - 1;
    remaining_b_ = gop_size_ - anchors;
  }
  if (type == 'P') remaining_p_ = std::max(0, remaining_p_ - 1);
  if (type == 'B') remaining_b_ = std::max(0, remaining_b_ - 1);
  remaining_gop_bits_ -= static_cast<double>(bits);
  pictures_in_gop_ = (pictures_in_gop_ + 1) % gop_size_;
}

void RateController::remove_from_buffer(std::int64_t bits) {
  // The picture leaves the buffer; one frame period of channel bits arrives before the next.
  fullness_before_removal_ = std::min(buffer_bits_, fullness_before_removal_ - static_cast<double>(bits) + frame_bits());
}

double RateController::gop_budget() const {
  // A GOP's share of the channel, corrected by half the buffer's distance from half full:
  // TM5's carried-over remainder would ignore what the decoder's buffer actually holds.
  return frame_bits() * gop_size_ + 0.5 * (fullness_before_removal_ - 0.5 * buffer_bits_);
}

void RateController::set_bit_rate(std::int64_t bits_per_second) {
  if (bits_per_second == bit_rate_) return;
  // The rest of the current GOP is budgeted at the new rate.
  const int left = pictures_in_gop_ == 0 ? 0 : gop_size_ - pictures_in_gop_;
  remaining_gop_bits_ += static_cast<double>(bits_per_second - bit_rate_) / frame_rate_ * left;
  bit_rate_ = bits_per_second;
}

double RateController::vbv_delay_seconds() const { return fullness_before_removal_ / std::max<double>(1, bit_rate_); }

}  // namespace r2m::codec

#pragma once
// CBR rate control: TM5 step 1 (bit allocation over the GOP from per-type complexities
// X = bits * qscale) with a VBV model of the decoder's buffer. The model decides the
// quantiser_scale per picture; the encoder re-codes a picture that would underflow the
// buffer (coarser, then with less coded, then as a repeat of its reference) and stuffs one
// that would let it overflow, so the VBV is not violated while a repeated picture fits.
#include <cstdint>

namespace r2m::codec {

struct RateControlSetup {
  double frame_rate = 30.0;
  std::int64_t bit_rate = 0;
  std::int64_t vbv_buffer_bits = 0;
  int gop_size = 12;
  int anchor_distance = 3;
  bool nonlinear_qscale = false;
  int min_qscale = 1;
  int max_qscale = 112;
  // The most quantiser_scale_code may move from one coded picture to the next (0: no limit).
  // A live stream whose target follows the network needs it: TM5 alone answers a target that
  // halves with a qscale that doubles at once, visible as quality pumping.
  int max_qscale_step = 0;
};

class RateController {
 public:
  explicit RateController(const RateControlSetup& setup);

  void set_bit_rate(std::int64_t bits_per_second);
  std::int64_t bit_rate() const { return bit_rate_; }

  // quantiser_scale for the next coded picture (of type 'I', 'P' or 'B'), within
  // max_qscale_step of the last coded picture's; no side effects, so it also serves as the
  // prediction published with each frame's DCT.
  int choose_qscale(char picture_type) const;
  // Bits the next picture may have at most (the VBV fullness at its removal).
  double vbv_fullness() const { return fullness_before_removal_; }
  // Bits the next picture needs at least so the buffer does not overflow afterwards.
  std::int64_t minimum_picture_bits() const;
  // Larger legal quantiser_scale for a re-code after an underflow would have happened (within
  // max_qscale_step of the last picture's; the same scale when there is none).
  int coarser_qscale(int quantiser_scale) const;

  // Accounts a coded picture (its final size, including the `stuffing` bits in it).
  void picture_coded(char picture_type, std::int64_t bits, double mean_qscale, std::int64_t stuffing = 0);
  // Accounts a picture coded as a repeat of its reference in the slot of a picture of
  // `slot_type`: its bits leave the buffer, but it says nothing of the content's complexity
  // nor of the qscale. An I-picture's slot does not advance the GOP: the I-picture comes with
  // the next anchor instead.
  void picture_repeated(char slot_type, std::int64_t bits);
  double vbv_delay_seconds() const;

 private:
  double frame_bits() const { return bit_rate_ / frame_rate_; }
  int snap(double quantiser_scale) const;
  int slew_limited(int quantiser_scale) const;
  double gop_budget() const;
  void advance_gop(char picture_type, std::int64_t bits);
  void remove_from_buffer(std::int64_t bits);

  double frame_rate_;
  std::int64_t bit_rate_;
  double buffer_bits_;
  int gop_size_;
  int anchor_distance_;
  bool nonlinear_;
  int min_qscale_;
  int max_qscale_;
  int max_qscale_step_;
  int last_code_ = 0;  // quantiser_scale_code of the last coded picture (0: none yet)

  double complexity_i_, complexity_p_, complexity_b_;
  bool seen_i_ = false, seen_p_ = false, seen_b_ = false;  // a picture of the type was coded
  double remaining_gop_bits_ = 0;
  int remaining_p_ = 0, remaining_b_ = 0;
  int pictures_in_gop_ = 0;
  double fullness_before_removal_;
};

}  // namespace r2m::codec

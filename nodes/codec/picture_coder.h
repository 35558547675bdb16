#pragma once
// The coder of one picture: every macroblock's mode and vectors from the renderer's motion
// (macroblock_decisions.cpp), then the slices with the reconstruction alongside
// (slice_coding.cpp). It owns the slice-level state of the syntax.
#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "nodes/camera/motion_field.h"
#include "nodes/codec/bit_writer.h"
#include "nodes/masking/luma_dct.h"
#include "nodes/codec/motion_candidates.h"
#include "nodes/codec/mpeg_encoder.h"
#include "nodes/codec/padded_frame.h"
#include "nodes/codec/quantiser.h"

namespace r2m::codec::encoder {

enum class MacroblockMode : std::uint8_t { intra, forward, backward, bidirectional };

struct MacroblockChoice {
  MacroblockMode mode = MacroblockMode::intra;
  MotionVector forward;
  MotionVector backward;
};

inline bool uses_forward(MacroblockMode mode) {
  return mode == MacroblockMode::forward || mode == MacroblockMode::bidirectional;
}
inline bool uses_backward(MacroblockMode mode) {
  return mode == MacroblockMode::backward || mode == MacroblockMode::bidirectional;
}

// How much of a picture is coded: everything the decisions want; DC only for intra and
// prediction without residual (what a nearly empty VBV still affords); or nothing but the
// reference again (every macroblock predicted from it at the zero vector with no residual,
// skipped where the syntax allows), the picture a decoder shows as a repeat of the last.
enum class CodingEffort { full, minimal, repeat };

class PictureCoder {
 public:
  struct Context {
    const EncoderSettings* settings;
    bool mpeg1;
    bool nonlinear;
    int macroblocks_x, macroblocks_y;
    const QuantiserMatrix* intra_matrix;
    const QuantiserMatrix* non_intra_matrix;
    const std::array<QuantiserSteps, 113>* intra_steps;
    const std::array<QuantiserSteps, 113>* non_intra_steps;
    int max_f_code_horizontal, max_f_code_vertical;
  };

  PictureCoder(const Context& context, char type, const PaddedFrame& source, const LumaDct* source_dct,
               const PaddedFrame* forward_reference, const PaddedFrame* backward_reference,
               const camera::SampledMotionField* forward_field, const camera::SampledMotionField* backward_field,
               const std::vector<int>& macroblock_qscale, CodingEffort effort, std::shared_ptr<PaddedFrame> reconstruction)
      : c_(context),
        type_(type),
        source_(source),
        source_dct_(source_dct),
        forward_reference_(forward_reference),
        backward_reference_(backward_reference),
        forward_field_(forward_field),
        backward_field_(backward_field),
        macroblock_qscale_(macroblock_qscale),
        minimal_(effort != CodingEffort::full),
        repeat_(effort == CodingEffort::repeat),
        reconstruction_(std::move(reconstruction)),
        choices_(static_cast<std::size_t>(context.macroblocks_x) * context.macroblocks_y) {}

  // Phase 1: every macroblock's mode and vectors (neighbours feed the candidates).
  void decide();

  const std::array<int, 2>& forward_f_code() const { return forward_f_code_; }
  const std::array<int, 2>& backward_f_code() const { return backward_f_code_; }

  // Phase 2: slices into `out`, reconstruction alongside. Slices are independent in the
  // syntax (predictors reset at each), so rows are coded in parallel into their own writers
  // and joined in order: the same bytes on any thread count.
  void code_slices(BitWriter& out);

  std::shared_ptr<PaddedFrame> reconstruction() const { return reconstruction_; }
  double mean_qscale() const { return qscale_count_ > 0 ? qscale_sum_ / qscale_count_ : 0.0; }
  const EncoderStatistics& counts() const { return counts_; }

 private:
  struct SliceOutput {
    BitWriter writer;
    double qscale_sum = 0;
    int qscale_count = 0;
    EncoderStatistics counts;
  };

  std::size_t index(int mb_x, int mb_y) const { return static_cast<std::size_t>(mb_y) * c_.macroblocks_x + mb_x; }

  // --- macroblock decisions (macroblock_decisions.cpp) ------------------------------------
  void vector_bounds(int mb_x, int mb_y, MotionVector& low, MotionVector& high) const;
  int luma_sad(const PaddedFrame& reference, int mb_x, int mb_y, const MotionVector& v);
  MotionVector best_vector(const PaddedFrame& reference, const camera::SampledMotionField* field, int mb_x, int mb_y,
                           bool backward, int& best_cost);
  // Rate term of the mode decisions: SAD units per bit, growing with the quantiser step.
  int lambda_for(int mb_x, int mb_y) const { return std::max(1, macroblock_qscale_[index(mb_x, mb_y)] / 2); }
  MacroblockChoice decide_macroblock(int mb_x, int mb_y);

  // --- slices (slice_coding.cpp) ----------------------------------------------------------
  void predict_luma(const PaddedFrame& reference, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out) const;
  static void predict_chroma(const Plane& plane, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out);
  void predict_macroblock(const MacroblockChoice& choice, int mb_x, int mb_y, std::uint8_t* prediction) const;
  void code_slice(SliceOutput& slice, int mb_y);
  void keep_last_macroblock_visible(BitWriter& out, std::int64_t begin);
  QuantiserSetup make_setup(int quantiser_scale) const;
  void block_activities(int mb_x, int mb_y, const std::uint8_t* prediction, int (&activities)[6]) const;
  void reconstruct(const MacroblockChoice& choice, int mb_x, int mb_y, const std::uint8_t* prediction,
                   std::int16_t (&levels)[6][64], int pattern, const QuantiserSetup& setup, std::int16_t* work);
  static void count(const MacroblockChoice& choice, bool skip, EncoderStatistics& counts);

  const Context& c_;
  char type_;
  const PaddedFrame& source_;
  const LumaDct* source_dct_;  // null: transform intra luma here
  const PaddedFrame* forward_reference_;
  const PaddedFrame* backward_reference_;
  const camera::SampledMotionField* forward_field_;
  const camera::SampledMotionField* backward_field_;
  const std::vector<int>& macroblock_qscale_;
  bool minimal_;  // no residual, DC only for intra
  bool repeat_;   // the zero vector toward the reference everywhere
  std::shared_ptr<PaddedFrame> reconstruction_;
  std::vector<MacroblockChoice> choices_;
  MotionVector predictor_[2];  // during decide(): the coder's vector predictors, as they will be
  std::array<int, 2> forward_f_code_{1, 1};
  std::array<int, 2> backward_f_code_{1, 1};
  double qscale_sum_ = 0;
  int qscale_count_ = 0;
  EncoderStatistics counts_;
};

}  // namespace r2m::codec::encoder

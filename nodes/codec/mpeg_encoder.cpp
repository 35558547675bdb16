#include "nodes/codec/mpeg_encoder.h"

#include <algorithm>
#include <cmath>
#include <span>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include "nodes/codec/bit_writer.h"
#include "nodes/codec/dct.h"
#include "nodes/codec/encoder_settings.h"
#include "nodes/codec/motion_candidates.h"
#include "nodes/codec/mpeg_headers.h"
#include "nodes/codec/padded_frame.h"
#include "nodes/codec/picture_coder.h"
#include "nodes/codec/rate_control.h"

// The encoder proper: frames in display order, the GOP structure and B-picture reordering,
// the luma DCT published for the perceptual model, and under CBR the ladder of ever cheaper
// codings that keeps the VBV from underflowing. The parts of a picture's coding live in
// picture_coder.h (decisions and slices), mpeg_headers.h, macroblock_vlc.h and
// rd_quantisation.h; the levels and settings checks in encoder_settings.h.
namespace r2m::codec {

using encoder::CodingEffort;
using encoder::FrameRecycler;
using encoder::PaddedFrame;
using encoder::Recycler;

struct MpegEncoder::Impl {
  struct PendingFrame {
    int display = 0;
    char type = 'I';
    std::shared_ptr<const image::YuvFrame> source;
    std::shared_ptr<PaddedFrame> padded;
    std::shared_ptr<const camera::MotionSource> motion;
    std::shared_ptr<const QuantiserMap> quantiser_map;
    std::shared_ptr<const LumaDct> luma_dct;
  };
  struct Anchor {
    int display = 0;
    std::shared_ptr<PaddedFrame> reconstruction;
    std::shared_ptr<const camera::MotionSource> motion;
  };
  struct PictureJob {
    const PendingFrame* frame = nullptr;
    char type = 'I';
    const PaddedFrame* forward_reference = nullptr;
    const PaddedFrame* backward_reference = nullptr;
    const camera::SampledMotionField* forward_field = nullptr;
    const camera::SampledMotionField* backward_field = nullptr;
    bool starts_gop = false;
    int gop_first_display = 0;
    bool backward_only = false;  // leading B-pictures of a closed GOP
  };
  struct PictureResult {
    std::vector<std::uint8_t> bytes;
    std::shared_ptr<PaddedFrame> reconstruction;
    double mean_qscale = 0;
    bool repeated = false;  // a repeat of the reference (the VBV afforded nothing more)
    EncoderStatistics counts;
  };

  EncoderSettings settings;
  const MpegLevel* level = nullptr;
  int coded_width = 0, coded_height = 0;
  int macroblocks_x = 0, macroblocks_y = 0;
  bool mpeg1 = false;
  bool nonlinear = false;
  QuantiserMatrix intra_matrix{}, non_intra_matrix{};
  std::array<QuantiserSteps, 113> intra_steps{}, non_intra_steps{};
  std::int64_t vbv_bits = 0;
  std::unique_ptr<RateController> rate_control;
  std::int64_t target_override = 0;

  bool started = false;
  int first_frame = 0;
  int gop_origin = 0;  // a display index whose GOP position is 0
  int next_frame = 0;
  int coded_count = 0;
  std::optional<Anchor> previous_anchor;
  std::vector<PendingFrame> waiting_b;
  std::map<std::pair<int, int>, std::shared_ptr<const camera::SampledMotionField>> field_cache;
  Recycler<camera::SampledMotionField> field_pool;
  FrameRecycler frame_pool;
  Recycler<LumaDct> luma_dct_pool;
  EncoderStatistics statistics;

  explicit Impl(EncoderSettings s) : settings(std::move(s)) {
    const auto errors = settings.validate();
    if (!errors.empty()) {
      std::string message = "invalid MPEG encoder settings:";
      for (const auto& error : errors) message += "\n  - " + error;
      throw std::invalid_argument(message);
    }
    mpeg1 = settings.standard == VideoStandard::mpeg1;
    nonlinear = settings.nonlinear_qscale && !mpeg1;
    level = encoder::choose_level(settings);
    coded_width = encoder::round_up_16(settings.width);
    coded_height = encoder::round_up_16(settings.height);
    macroblocks_x = coded_width / 16;
    macroblocks_y = coded_height / 16;
    intra_matrix = settings.intra_matrix.value_or(kDefaultIntraMatrix);
    non_intra_matrix = settings.non_intra_matrix.value_or(kDefaultNonIntraMatrix);
    for (int scale = 1; scale <= 112; ++scale) {
      intra_steps[scale] = make_quantiser_steps(intra_matrix, scale);
      non_intra_steps[scale] = make_quantiser_steps(non_intra_matrix, scale);
    }
    vbv_bits = settings.vbv_buffer_bits > 0 ? settings.vbv_buffer_bits
               : settings.rate_control == RateControlMode::constant_bitrate
                   ? std::min(level->max_vbv_bits, settings.bit_rate)
                   : level->max_vbv_bits;
    if (settings.rate_control == RateControlMode::constant_bitrate) {
      RateControlSetup setup;
      setup.frame_rate = frame_rate();
      setup.bit_rate = settings.bit_rate;
      setup.vbv_buffer_bits = vbv_bits;
      setup.gop_size = settings.gop_size;
      setup.anchor_distance = settings.anchor_distance;
      setup.nonlinear_qscale = nonlinear;
      setup.min_qscale = settings.min_qscale;
      setup.max_qscale = settings.max_qscale;
      setup.max_qscale_step = settings.max_qscale_step;
      rate_control = std::make_unique<RateController>(setup);
    }
  }

  double frame_rate() const { return static_cast<double>(settings.fps_numerator) / settings.fps_denominator; }
  bool cbr() const { return rate_control != nullptr; }

  // Where `display` falls in its GOP. GOPs count from the first frame, or from the anchor that
  // took the place of an I-picture that did not fit the VBV.
  int gop_position(int display) const {
    const int offset = (display - gop_origin) % settings.gop_size;
    return offset < 0 ? offset + settings.gop_size : offset;
  }

  char display_type(int display) const {
    const int position = gop_position(display);
    if (position == 0) return 'I';
    if (position % settings.anchor_distance == 0) return 'P';
    return 'B';
  }

  std::int64_t bit_rate_for(int display) const {
    if (target_override > 0) return target_override;
    if (settings.bitrate_schedule.empty()) return settings.bit_rate;
    const auto position = static_cast<std::size_t>(display - first_frame);
    return settings.bitrate_schedule[std::min(position, settings.bitrate_schedule.size() - 1)];
  }

  int predicted_qscale(char type) const { return cbr() ? rate_control->choose_qscale(type) : settings.qscale; }

  QuantiserSetup quantiser_setup(int quantiser_scale) const {
    QuantiserSetup setup;
    setup.standard = settings.standard;
    setup.quantiser_scale = quantiser_scale;
    setup.intra_dc_precision_bits = settings.intra_dc_precision_bits;
    return setup;
  }

  // The legal quantiser_scale of every macroblock for a picture coded at `quantiser_scale`:
  // the map's values (rescaled under CBR so that their mean is the rate control's choice),
  // snapped to the scale type's table; the picture's value everywhere without a map.
  std::vector<int> macroblock_scales(const QuantiserMap* map, int quantiser_scale) const {
    std::vector<int> scales(static_cast<std::size_t>(macroblocks_x) * macroblocks_y, quantiser_scale);
    if (map == nullptr) return scales;
    const auto& values = map->quantiser_scale;
    double scale = 1.0;
    if (cbr()) {
      double mean = 0;
      for (float value : values) mean += value;
      mean /= static_cast<double>(values.size());
      scale = mean > 0 ? quantiser_scale / mean : 1.0;
    }
    for (std::size_t i = 0; i < values.size(); ++i)
      scales[i] = quantiser_scale_from_code(nearest_quantiser_scale_code(values[i] * scale, nonlinear), nonlinear);
    return scales;
  }

  void describe_gop_position(int display, LumaDct& dct) const {
    dct.picture_type = display_type(display);
    dct.gop_position = gop_position(display);
    dct.gop_size = settings.gop_size;
    dct.anchor_distance = settings.anchor_distance;
  }

  std::shared_ptr<LumaDct> luma_dct_of(const PaddedFrame& frame, int display, int quantiser_scale) {
    auto dct = luma_dct_pool.get([] { return std::make_shared<LumaDct>(); });
    dct->width = coded_width;
    dct->height = coded_height;
    dct->frame = display;
    dct->quantiser_scale = quantiser_scale;
    dct->intra_dc_precision_bits = settings.intra_dc_precision_bits;
    dct->intra_matrix = intra_matrix;
    dct->macroblock_quantiser_scale.clear();
    describe_gop_position(display, *dct);
    const int blocks = (coded_width / 8) * (coded_height / 8);
    // A recycled payload has these sizes already: resize neither allocates nor fills then.
    dct->original.resize(static_cast<std::size_t>(blocks) * 64);
    const bool dequantise = settings.publish_dequantised;
    if (dequantise)
      dct->dequantized.resize(dct->original.size());
    else
      dct->dequantized.clear();
    const int blocks_x = coded_width / 8;
    const QuantiserSetup setup = quantiser_setup(quantiser_scale);
    // Rows of blocks are independent; each writes only its own slots (deterministic). Each
    // block is transformed and requantised while it is in the cache.
    // blocks_x is even (whole macroblocks): the blocks go in horizontal pairs.
    tbb::parallel_for(0, coded_height / 8, [&](int by) {
      for (int bx = 0; bx < blocks_x; bx += 2) {
        const std::size_t offset = (static_cast<std::size_t>(by) * blocks_x + bx) * 64;
        float* original = dct->original.data() + offset;
        forward_dct_pair(frame.y.at(bx * 8, by * 8), frame.y.width, original, original + 64);
        if (!dequantise) continue;
        float* dequantized = dct->dequantized.data() + offset;
        requantise_block(original, setup, dequantized);
        requantise_block(original + 64, setup, dequantized + 64);
      }
    });
    return dct;
  }

  // c~ of one block: the intra levels at setup's scale, reconstructed as the decoder does.
  void requantise_block(const float* original, const QuantiserSetup& setup, float* dequantized) const {
    requantise_intra(original, intra_matrix, intra_steps[setup.quantiser_scale], setup, dequantized);
  }

  // c~ of every block at its macroblock's scale.
  void requantise(LumaDct& dct, std::span<const int> scales) const {
    const int blocks_x = coded_width / 8;
    tbb::parallel_for(0, coded_height / 8, [&](int by) {
      for (int bx = 0; bx < blocks_x; ++bx) {
        const std::size_t offset = (static_cast<std::size_t>(by) * blocks_x + bx) * 64;
        requantise_block(dct.original.data() + offset, quantiser_setup(scales[(by / 2) * macroblocks_x + bx / 2]),
                         dct.dequantized.data() + offset);
      }
    });
  }

  // The adaptive-quantisation hook: multipliers from the frame's DCT become its quantiser map,
  // and the published DCT is requantised at the scales the coder will use (as predicted now;
  // CBR may still choose another picture qscale at coding time).
  std::shared_ptr<const QuantiserMap> adapt_quantiser(LumaDct& dct) {
    const std::vector<float> multipliers = settings.macroblock_multipliers(dct);
    if (multipliers.size() != static_cast<std::size_t>(macroblocks_x) * macroblocks_y)
      throw std::invalid_argument("MpegEncoder: macroblock_multipliers returned " + std::to_string(multipliers.size()) +
                                  " values for " + std::to_string(macroblocks_x * macroblocks_y) + " macroblocks");
    auto map = std::make_shared<QuantiserMap>();
    map->macroblocks_x = macroblocks_x;
    map->macroblocks_y = macroblocks_y;
    map->quantiser_scale.resize(multipliers.size());
    for (std::size_t i = 0; i < multipliers.size(); ++i)
      map->quantiser_scale[i] = multipliers[i] * static_cast<float>(dct.quantiser_scale);
    dct.macroblock_quantiser_scale = macroblock_scales(map.get(), dct.quantiser_scale);
    double sum = 0;
    for (int scale : dct.macroblock_quantiser_scale) sum += scale;
    if (settings.publish_dequantised) requantise(dct, dct.macroblock_quantiser_scale);
    dct.quantiser_scale = static_cast<int>(std::lround(sum / static_cast<double>(multipliers.size())));
    return map;
  }

  const camera::SampledMotionField* field_toward(const PendingFrame& frame, const Anchor& reference) {
    if (!frame.motion) return nullptr;
    const auto key = std::make_pair(frame.display, reference.display);
    auto found = field_cache.find(key);
    if (found == field_cache.end()) {
      std::shared_ptr<camera::SampledMotionField> field =
          field_pool.get([] { return std::make_shared<camera::SampledMotionField>(); });
      frame.motion->toward_rows(reference.display, encoder::kMotionRowStep, reference.motion.get(), *field);
      // summarise_field reads the rows it asked for by their position in these arrays.
      const std::size_t samples = static_cast<std::size_t>(field->width) * field->rows();
      if (field->row_step != encoder::kMotionRowStep || field->dx.size() != samples || field->dy.size() != samples ||
          field->valid.size() != samples)
        throw std::invalid_argument("MpegEncoder: the motion of frame " + std::to_string(frame.display) + " toward " +
                                    std::to_string(reference.display) + " is not every " +
                                    std::to_string(encoder::kMotionRowStep) + "th row of the picture");
      found = field_cache.emplace(key, std::move(field)).first;
    }
    return found->second.get();
  }

  void forget_fields_of(int display) {
    for (auto it = field_cache.begin(); it != field_cache.end();)
      it = it->first.first == display ? field_cache.erase(it) : std::next(it);
  }

  // -------------------------------------------------------------------------------------
  PushResult push(int frame_index, std::shared_ptr<const image::YuvFrame> picture,
                  std::shared_ptr<const camera::MotionSource> motion, std::shared_ptr<const QuantiserMap> map) {
    if (!started) {
      // The stream starts wherever the pipeline does; GOPs and schedules count from here.
      first_frame = next_frame = gop_origin = frame_index;
      started = true;
    }
    if (frame_index != next_frame)
      throw std::invalid_argument("MpegEncoder::push: expected frame " + std::to_string(next_frame) + ", got " +
                                  std::to_string(frame_index));
    if (!picture || picture->width != settings.width || picture->height != settings.height)
      throw std::invalid_argument("MpegEncoder::push: frame size differs from the settings");
    if (map && (map->macroblocks_x != macroblocks_x || map->macroblocks_y != macroblocks_y ||
                map->quantiser_scale.size() != static_cast<std::size_t>(macroblocks_x) * macroblocks_y))
      throw std::invalid_argument("MpegEncoder::push: quantiser map does not match the macroblock grid");
    ++next_frame;

    PendingFrame frame;
    frame.display = frame_index;
    frame.type = display_type(frame_index);
    frame.source = std::move(picture);
    frame.padded = encoder::pad_frame(frame.source, coded_width, coded_height, frame_pool);
    frame.motion = std::move(motion);
    frame.quantiser_map = std::move(map);
    if (settings.publish_luma_dct) {
      std::shared_ptr<LumaDct> dct = luma_dct_of(*frame.padded, frame_index, predicted_qscale(frame.type));
      if (settings.macroblock_multipliers) frame.quantiser_map = adapt_quantiser(*dct);
      frame.luma_dct = std::move(dct);
    }

    PushResult result;
    result.luma_dct = frame.luma_dct;
    if (frame.type == 'B') {
      waiting_b.push_back(std::move(frame));
      return result;
    }
    code_anchor_and_waiting(std::move(frame), result);
    return result;
  }

  PushResult flush() {
    PushResult result;
    if (!waiting_b.empty()) {
      PendingFrame last = std::move(waiting_b.back());
      waiting_b.pop_back();
      last.type = 'P';
      code_anchor_and_waiting(std::move(last), result);
    }
    if (coded_count > 0 && !sequence_ended) {
      BitWriter end;
      encoder::write_sequence_end(end);
      auto bytes = end.take_bytes();
      if (!result.pictures.empty()) {
        auto& last_bytes = result.pictures.back().bytes;
        last_bytes.insert(last_bytes.end(), bytes.begin(), bytes.end());
      } else {
        result.end_of_sequence = std::move(bytes);
      }
      sequence_ended = true;
    }
    return result;
  }
  bool sequence_ended = false;

  void code_anchor_and_waiting(PendingFrame anchor_frame, PushResult& result) {
    const bool starts_gop = anchor_frame.type == 'I';
    const int gop_first_display = previous_anchor && starts_gop ? previous_anchor->display + 1 : anchor_frame.display;

    PictureJob job;
    job.frame = &anchor_frame;
    job.type = anchor_frame.type;
    job.starts_gop = starts_gop || coded_count == 0;
    if (job.type == 'P') {
      job.forward_reference = previous_anchor->reconstruction.get();
      job.forward_field = field_toward(anchor_frame, *previous_anchor);
    }
    job.gop_first_display = job.starts_gop ? gop_first_display : current_gop_first_display;
    // May turn an I-picture that does not fit into a repeat of the previous anchor.
    auto anchor_result = code_picture(job);
    if (job.starts_gop) current_gop_first_display = job.gop_first_display;
    Anchor next_anchor{anchor_frame.display, anchor_result.reconstruction, anchor_frame.motion};
    emit(job, std::move(anchor_result), result);

    for (PendingFrame& b_frame : waiting_b) {
      PictureJob b_job;
      b_job.frame = &b_frame;
      b_job.type = 'B';
      b_job.gop_first_display = current_gop_first_display;
      b_job.backward_only = settings.closed_gop && job.starts_gop;
      b_job.backward_reference = next_anchor.reconstruction.get();
      b_job.backward_field = field_toward(b_frame, next_anchor);
      if (!b_job.backward_only) {
        b_job.forward_reference = previous_anchor->reconstruction.get();
        b_job.forward_field = field_toward(b_frame, *previous_anchor);
      }
      emit(b_job, code_picture(b_job), result);
      forget_fields_of(b_frame.display);
    }
    waiting_b.clear();
    forget_fields_of(anchor_frame.display);
    previous_anchor = std::move(next_anchor);
  }
  int current_gop_first_display = 0;

  void emit(const PictureJob& job, PictureResult coded, PushResult& result) {
    CodedPicture picture;
    picture.display_index = job.frame->display;
    picture.picture_type = job.type;
    picture.pts = job.frame->display;
    picture.dts = first_frame + coded_count - (settings.anchor_distance > 1 ? 1 : 0);
    picture.quantiser_scale = static_cast<int>(std::lround(coded.mean_qscale));
    picture.repeated = coded.repeated;
    picture.psnr_y = encoder::luma_psnr(*job.frame->source, *coded.reconstruction);
    picture.bytes = std::move(coded.bytes);
    ++coded_count;
    statistics.intra_macroblocks += coded.counts.intra_macroblocks;
    statistics.forward_macroblocks += coded.counts.forward_macroblocks;
    statistics.backward_macroblocks += coded.counts.backward_macroblocks;
    statistics.bidirectional_macroblocks += coded.counts.bidirectional_macroblocks;
    statistics.skipped_macroblocks += coded.counts.skipped_macroblocks;
    statistics.picture_bits.push_back(static_cast<std::int64_t>(picture.bytes.size()) * 8);
    result.reconstructions.push_back(encoder::crop_frame(*coded.reconstruction, settings.width, settings.height));
    result.pictures.push_back(std::move(picture));
  }

  // -------------------------------------------------------------------------------------
  // Under CBR a picture that would underflow the VBV is coded again with less: a coarser
  // qscale, then DC only / prediction without residual, then as a repeat of its reference (an
  // I-picture's slot then holds a repeat and the next anchor becomes the I-picture). A stream
  // never ends for want of bits: when not even a repeat fits (a bit rate below one repeat
  // per frame, or the very first picture), the smallest picture goes out and the underflow
  // is counted.
  PictureResult code_picture(PictureJob& job) {
    if (!cbr()) return code_picture_at(job, settings.qscale, 0xFFFF);
    rate_control->set_bit_rate(bit_rate_for(job.frame->display));
    int quantiser_scale = rate_control->choose_qscale(job.type);
    const double available = rate_control->vbv_fullness();
    const int vbv_delay = static_cast<int>(std::min(65534.0, std::floor(90000.0 * rate_control->vbv_delay_seconds())));
    PictureResult coded = code_picture_at(job, quantiser_scale, vbv_delay);
    CodingEffort effort = CodingEffort::full;
    const char slot_type = job.type;
    auto fits = [&] { return static_cast<double>(coded.bytes.size()) * 8 <= available; };
    while (!fits()) {
      const int coarser = rate_control->coarser_qscale(quantiser_scale);
      if (coarser != quantiser_scale) {
        quantiser_scale = coarser;
      } else if (effort == CodingEffort::full) {
        effort = CodingEffort::minimal;
      } else if (effort == CodingEffort::minimal && previous_anchor) {
        effort = CodingEffort::repeat;
        if (job.type == 'I') become_repeat_of_previous_anchor(job);
      } else {
        ++statistics.vbv_underflows;
        break;
      }
      ++statistics.reencoded_pictures;
      coded = code_picture_at(job, quantiser_scale, vbv_delay, effort);
    }
    if (effort == CodingEffort::repeat) {
      ++statistics.repeated_pictures;
      coded.repeated = true;
      // What the decoder shows is the reference at its qscale: report that, not the ladder's.
      coded.mean_qscale = last_coded_qscale > 0 ? last_coded_qscale : quantiser_scale;
    }
    const std::int64_t minimum = rate_control->minimum_picture_bits();
    const std::int64_t bits = static_cast<std::int64_t>(coded.bytes.size()) * 8;
    std::int64_t stuffing = 0;
    if (bits < minimum) {
      stuffing = (minimum - bits + 7) / 8;
      coded.bytes.insert(coded.bytes.end(), static_cast<std::size_t>(stuffing), 0);
      statistics.stuffing_bytes += stuffing;
    }
    statistics.vbv_fullness_before_removal.push_back(available);
    const auto final_bits = static_cast<std::int64_t>(coded.bytes.size()) * 8;
    if (effort == CodingEffort::repeat) {
      rate_control->picture_repeated(slot_type, final_bits);
    } else {
      rate_control->picture_coded(job.type, final_bits, coded.mean_qscale, 8 * stuffing);
      last_coded_qscale = coded.mean_qscale;
    }
    return coded;
  }
  double last_coded_qscale = 0;

  // The I-picture that did not fit becomes a P-picture repeating the previous anchor, inside
  // the current GOP; the GOPs are counted from the next anchor on, which becomes the I-picture.
  void become_repeat_of_previous_anchor(PictureJob& job) {
    job.type = 'P';
    job.starts_gop = false;
    job.gop_first_display = current_gop_first_display;
    job.forward_reference = previous_anchor->reconstruction.get();
    job.forward_field = nullptr;
    gop_origin = job.frame->display + settings.anchor_distance;
  }

  // One coding of the picture at `quantiser_scale` and `effort`: headers, then the picture coder.
  PictureResult code_picture_at(const PictureJob& job, int quantiser_scale, int vbv_delay,
                                CodingEffort effort = CodingEffort::full);
};

MpegEncoder::Impl::PictureResult MpegEncoder::Impl::code_picture_at(const PictureJob& job, int quantiser_scale,
                                                                   int vbv_delay, CodingEffort effort) {
  // Per-macroblock quantiser_scale: the map (rescaled under CBR) or the picture's value.
  const std::vector<int> macroblock_qscale = macroblock_scales(job.frame->quantiser_map.get(), quantiser_scale);

  encoder::PictureCoder::Context context{&settings,       mpeg1,          nonlinear,
                                         macroblocks_x,   macroblocks_y,  &intra_matrix,
                                         &non_intra_matrix, &intra_steps, &non_intra_steps,
                                         level->max_horizontal_f_code, level->max_vertical_f_code};
  encoder::PictureCoder coder(context, job.type, *job.frame->padded, job.frame->luma_dct.get(), job.forward_reference,
                              job.backward_reference, job.forward_field, job.backward_field, macroblock_qscale, effort,
                              encoder::allocate_frame(frame_pool, coded_width, coded_height));
  coder.decide();

  BitWriter out;
  if (job.starts_gop) {
    encoder::write_sequence_header(out, {.settings = &settings,
                                         .level = level,
                                         .vbv_bits = vbv_bits,
                                         .constant_bitrate = cbr(),
                                         .intra_matrix = &intra_matrix,
                                         .non_intra_matrix = &non_intra_matrix});
    encoder::write_gop_header(out, job.gop_first_display - first_frame, frame_rate(),
                              settings.closed_gop || coded_count == 0);
  }
  encoder::write_picture_header(out,
                                {.type = job.type,
                                 .temporal_reference = job.frame->display - job.gop_first_display,
                                 .vbv_delay = vbv_delay,
                                 .forward = job.type != 'I' && job.forward_reference != nullptr,
                                 .forward_f_code = coder.forward_f_code(),
                                 .backward_f_code = coder.backward_f_code()},
                                settings);
  coder.code_slices(out);

  PictureResult result;
  result.bytes = out.take_bytes();
  result.reconstruction = coder.reconstruction();
  result.mean_qscale = coder.mean_qscale() > 0 ? coder.mean_qscale() : quantiser_scale;
  result.counts = coder.counts();
  return result;
}

// =======================================================================================

MpegEncoder::MpegEncoder(EncoderSettings settings) : impl_(std::make_unique<Impl>(std::move(settings))) {}
MpegEncoder::~MpegEncoder() = default;

PushResult MpegEncoder::push(int frame, std::shared_ptr<const image::YuvFrame> picture,
                             std::shared_ptr<const camera::MotionSource> motion,
                             std::shared_ptr<const QuantiserMap> quantiser_map) {
  return impl_->push(frame, std::move(picture), std::move(motion), std::move(quantiser_map));
}

PushResult MpegEncoder::flush() { return impl_->flush(); }

void MpegEncoder::set_target_bitrate(std::int64_t bits_per_second) { impl_->target_override = bits_per_second; }

StreamInfo MpegEncoder::info() const {
  StreamInfo info;
  info.standard = impl_->settings.standard;
  info.width = impl_->settings.width;
  info.height = impl_->settings.height;
  info.fps_numerator = impl_->settings.fps_numerator;
  info.fps_denominator = impl_->settings.fps_denominator;
  info.bit_rate = impl_->cbr() ? encoder::peak_bit_rate(impl_->settings) : 0;
  info.max_b_frames = impl_->settings.anchor_distance - 1;
  return info;
}

const EncoderSettings& MpegEncoder::settings() const { return impl_->settings; }
const EncoderStatistics& MpegEncoder::statistics() const { return impl_->statistics; }
std::string MpegEncoder::level_name() const { return impl_->level->name; }

}  // namespace r2m::codec

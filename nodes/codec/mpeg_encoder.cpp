#include "nodes/codec/mpeg_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <span>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include <immintrin.h>

#include "nodes/codec/bit_writer.h"
#include "nodes/codec/dct.h"
#include "nodes/codec/motion_compensation.h"
#include "nodes/codec/rate_control.h"
#include "nodes/codec/vlc_tables.h"

namespace r2m::codec {
namespace {

constexpr std::uint8_t kPictureStartCode = 0x00;
constexpr std::uint8_t kSequenceHeaderCode = 0xB3;
constexpr std::uint8_t kExtensionStartCode = 0xB5;
constexpr std::uint8_t kSequenceEndCode = 0xB7;
constexpr std::uint8_t kGroupStartCode = 0xB8;

// ---------------------------------------------------------------------------------------
// Levels (ISO/IEC 13818-2 Table 8-10 ff.) and frame rates (Table 6-4).

struct LevelLimits {
  const char* name;
  int profile_and_level;
  int max_width, max_height;
  double max_frame_rate;
  double max_luma_rate;
  std::int64_t max_bit_rate;
  std::int64_t max_vbv_bits;
  int max_horizontal_f_code, max_vertical_f_code;
};
constexpr LevelLimits kLevels[] = {
    {"main", 0x48, 720, 576, 30, 10368000, 15000000, 1835008, 8, 5},
    {"high-1440", 0x46, 1440, 1152, 60, 47001600, 60000000, 7340032, 9, 5},
    {"high", 0x44, 1920, 1152, 60, 62668800, 80000000, 9781248, 9, 5},
};
// MPEG-1 has no levels; these bound what its header fields can carry.
constexpr LevelLimits kMpeg1Limits = {"", 0, 4095, 2800, 60, 1e12, 104857200, 1023 * 16384, 7, 7};

struct FrameRate {
  int numerator, denominator, code;
};
constexpr FrameRate kFrameRates[] = {{24000, 1001, 1}, {24, 1, 2}, {25, 1, 3}, {30000, 1001, 4},
                                     {30, 1, 5},       {50, 1, 6}, {60000, 1001, 7}, {60, 1, 8}};

int frame_rate_code(int numerator, int denominator) {
  for (const FrameRate& rate : kFrameRates)
    if (static_cast<std::int64_t>(rate.numerator) * denominator == static_cast<std::int64_t>(numerator) * rate.denominator)
      return rate.code;
  return 0;
}

int round_up_16(int value) { return (value + 15) & ~15; }

std::int64_t peak_bit_rate(const EncoderSettings& s) {
  std::int64_t peak = s.bit_rate;
  for (std::int64_t rate : s.bitrate_schedule) peak = std::max(peak, rate);
  return peak;
}

const LevelLimits* choose_level(const EncoderSettings& s) {
  if (s.standard == VideoStandard::mpeg1) return &kMpeg1Limits;
  const double fps = static_cast<double>(s.fps_numerator) / std::max(1, s.fps_denominator);
  for (const LevelLimits& level : kLevels) {
    if (s.width <= level.max_width && s.height <= level.max_height && fps <= level.max_frame_rate + 1e-9 &&
        static_cast<double>(s.width) * s.height * fps <= level.max_luma_rate &&
        peak_bit_rate(s) <= level.max_bit_rate && s.vbv_buffer_bits <= level.max_vbv_bits)
      return &level;
  }
  return nullptr;
}

// ---------------------------------------------------------------------------------------
// Frames padded to whole macroblocks (edge samples repeated), the encoder's working format:
// image::YuvFrames of the coded size, so that frames already whole macroblocks are used and
// handed out without copies.

// A view of one plane. Writable only through frames the encoder allocated itself.
struct Plane {
  std::uint8_t* samples = nullptr;
  int width = 0;
  int height = 0;
  std::uint8_t* at(int x, int y) const { return samples + static_cast<std::size_t>(y) * width + x; }
};

struct Frame {
  std::shared_ptr<const image::YuvFrame> image;
  Plane y, cb, cr;

  explicit Frame(std::shared_ptr<const image::YuvFrame> coded) : image(std::move(coded)) {
    auto view = [](const std::vector<std::uint8_t>& samples, int w, int h) {
      return Plane{const_cast<std::uint8_t*>(samples.data()), w, h};
    };
    y = view(image->y, image->width, image->height);
    cb = view(image->cb, image->chroma_width(), image->chroma_height());
    cr = view(image->cr, image->chroma_width(), image->chroma_height());
  }
};

// Hands out buffers again once every consumer has released them, so the large per-frame
// outputs (reconstructions, luma DCTs) do not cost fresh pages and page faults each frame.
template <typename T>
class Recycler {
 public:
  template <typename Make>
  std::shared_ptr<T> get(Make make) {
    // use_count() == 1: only this pool holds it, and nobody can take a new reference but us.
    for (auto& item : items_)
      if (item.use_count() == 1) return item;
    auto fresh = make();
    if (items_.size() < kKept) items_.push_back(fresh);
    return fresh;
  }

 private:
  static constexpr std::size_t kKept = 12;
  std::vector<std::shared_ptr<T>> items_;
};

using FrameRecycler = Recycler<image::YuvFrame>;

std::shared_ptr<Frame> allocate_frame(FrameRecycler& pool, int coded_width, int coded_height) {
  return std::make_shared<Frame>(pool.get([&] { return std::make_shared<image::YuvFrame>(coded_width, coded_height); }));
}

void pad_plane(const std::uint8_t* source, int width, int height, const Plane& plane) {
  for (int y = 0; y < plane.height; ++y) {
    const std::uint8_t* row = source + static_cast<std::size_t>(std::min(y, height - 1)) * width;
    std::uint8_t* out = plane.at(0, y);
    std::memcpy(out, row, width);
    std::memset(out + width, row[width - 1], plane.width - width);
  }
}

std::shared_ptr<Frame> pad_frame(std::shared_ptr<const image::YuvFrame> source, int coded_width, int coded_height,
                                 FrameRecycler& pool) {
  if (source->width == coded_width && source->height == coded_height) return std::make_shared<Frame>(std::move(source));
  auto frame = allocate_frame(pool, coded_width, coded_height);
  pad_plane(source->y.data(), source->width, source->height, frame->y);
  pad_plane(source->cb.data(), source->chroma_width(), source->chroma_height(), frame->cb);
  pad_plane(source->cr.data(), source->chroma_width(), source->chroma_height(), frame->cr);
  return frame;
}

std::shared_ptr<const image::YuvFrame> crop_frame(const Frame& frame, int width, int height) {
  if (frame.image->width == width && frame.image->height == height) return frame.image;
  auto out = std::make_shared<image::YuvFrame>(width, height);
  for (int y = 0; y < height; ++y) std::memcpy(out->y.data() + static_cast<std::size_t>(y) * width, frame.y.at(0, y), width);
  for (int y = 0; y < height / 2; ++y) {
    std::memcpy(out->cb.data() + static_cast<std::size_t>(y) * (width / 2), frame.cb.at(0, y), width / 2);
    std::memcpy(out->cr.data() + static_cast<std::size_t>(y) * (width / 2), frame.cr.at(0, y), width / 2);
  }
  return out;
}

double luma_psnr(const image::YuvFrame& source, const Frame& reconstruction) {
  double squared = 0;
  for (int y = 0; y < source.height; ++y) {
    const std::uint8_t* a = source.y.data() + static_cast<std::size_t>(y) * source.width;
    const std::uint8_t* b = reconstruction.y.at(0, y);
    std::int32_t row = 0;  // 255^2 * 4096 still fits: integer lanes vectorise
    for (int x = 0; x < source.width; ++x) {
      const int d = a[x] - b[x];
      row += d * d;
    }
    squared += row;
  }
  const double mse = squared / (static_cast<double>(source.width) * source.height);
  return mse <= 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

// ---------------------------------------------------------------------------------------

// Rows of the renderer's motion that summarise a macroblock: its rows 0 and 8. The renderer's
// vectors are smooth at that scale. Every other row gave the same candidates (bits to 0.01 %)
// as every row on the rendered Cornell box, Sponza and Sibenik sequences (codec_rendered_bench),
// every fourth and every eighth row the same BD-rate to 0.1 % (-19.8, -8.6 and -16.0 % against
// FFmpeg's EPZS at 300 frames); every eighth was 3-4 % faster in the whole encoder than every
// fourth. Only these rows are asked of the renderer, which computes no others.
constexpr int kMotionRowStep = 8;

struct MotionVector {
  int x = 0;  // half-pel units
  int y = 0;
  bool operator==(const MotionVector&) const = default;
};

enum class MacroblockMode : std::uint8_t { intra, forward, backward, bidirectional };

struct MacroblockChoice {
  MacroblockMode mode = MacroblockMode::intra;
  MotionVector forward;
  MotionVector backward;
};

bool uses_forward(MacroblockMode mode) { return mode == MacroblockMode::forward || mode == MacroblockMode::bidirectional; }
bool uses_backward(MacroblockMode mode) { return mode == MacroblockMode::backward || mode == MacroblockMode::bidirectional; }

// Smallest f_code whose range [-16 f, 16 f - 1] (half-pel, f = 2^(f_code-1)) holds `extent`.
int f_code_for(int most_negative, int most_positive) {
  for (int f_code = 1; f_code <= 9; ++f_code) {
    const int f = 1 << (f_code - 1);
    if (most_negative >= -16 * f && most_positive <= 16 * f - 1) return f_code;
  }
  return 9;
}

// How much of a picture is coded: everything the decisions want; DC only for intra and
// prediction without residual (what a nearly empty VBV still affords); or nothing but the
// reference again (every macroblock predicted from it at the zero vector with no residual,
// skipped where the syntax allows), the picture a decoder shows as a repeat of the last.
enum class CodingEffort { full, minimal, repeat };

}  // namespace

// =======================================================================================

std::vector<std::string> EncoderSettings::validate() const {
  std::vector<std::string> errors;
  const bool mpeg1 = standard == VideoStandard::mpeg1;
  if (macroblock_multipliers && !publish_luma_dct)
    errors.push_back("adaptive quantisation (macroblock_multipliers) needs publish_luma_dct");
  if (width <= 0 || height <= 0) errors.push_back("frame size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  if (width % 2 != 0 || height % 2 != 0)
    errors.push_back("frame size must be even for 4:2:0 chroma, got " + std::to_string(width) + "x" + std::to_string(height));
  if (mpeg1 && (width > 4095 || height > 2800)) errors.push_back("MPEG-1 frame size is limited to 4095x2800");
  if (frame_rate_code(fps_numerator, fps_denominator) == 0)
    errors.push_back("frame rate " + std::to_string(fps_numerator) + "/" + std::to_string(fps_denominator) +
                     " is not an MPEG frame rate (24000/1001, 24, 25, 30000/1001, 30, 50, 60000/1001, 60)");
  if (gop_size < 1) errors.push_back("GOP size N must be at least 1, got " + std::to_string(gop_size));
  if (anchor_distance < 1) errors.push_back("anchor distance M must be at least 1, got " + std::to_string(anchor_distance));
  if (anchor_distance > gop_size && gop_size >= 1)
    errors.push_back("anchor distance M = " + std::to_string(anchor_distance) + " exceeds the GOP size N = " + std::to_string(gop_size));
  if (mpeg1 && anchor_distance > 1) errors.push_back("MPEG-1 mode codes I and P pictures only: set anchor_distance (M) to 1");
  if (mpeg1 && nonlinear_qscale) errors.push_back("MPEG-1 has no non-linear quantiser scale");
  if (mpeg1 && intra_vlc_format) errors.push_back("MPEG-1 has no intra VLC format (Table B.15)");
  if (mpeg1 && intra_dc_precision_bits != 8) errors.push_back("MPEG-1 intra DC precision is 8 bits");
  if (!mpeg1 && (intra_dc_precision_bits < 8 || intra_dc_precision_bits > 10))
    errors.push_back("intra DC precision must be 8..10 bits, got " + std::to_string(intra_dc_precision_bits));
  const bool nonlinear = nonlinear_qscale && !mpeg1;
  if (!is_legal_quantiser_scale(qscale, nonlinear))
    errors.push_back("qscale " + std::to_string(qscale) +
                     (nonlinear ? " is not a non-linear quantiser_scale (1..112, Table 7-6)"
                                : " is not a linear quantiser_scale (even, 2..62)"));
  for (const auto* matrix : {&intra_matrix, &non_intra_matrix}) {
    if (!matrix->has_value()) continue;
    for (std::uint8_t weight : **matrix)
      if (weight == 0) {
        errors.push_back("quantiser matrix weights must be 1..255");
        break;
      }
  }
  if (intra_matrix && (*intra_matrix)[0] != 8) errors.push_back("the intra matrix's DC weight must be 8");
  if (motion_candidates < 1 || motion_candidates > 7)
    errors.push_back("motion_candidates must be 1..7, got " + std::to_string(motion_candidates));
  if (min_qscale > max_qscale) errors.push_back("min_qscale exceeds max_qscale");
  if (max_qscale_step < 0 || max_qscale_step > 31)
    errors.push_back("max_qscale_step must be 0..31 quantiser_scale codes, got " + std::to_string(max_qscale_step));
  if (bit_rate < 0) errors.push_back("bit_rate must not be negative");
  for (std::int64_t rate : bitrate_schedule)
    if (rate <= 0) {
      errors.push_back("bitrate_schedule entries must be positive");
      break;
    }
  if (rate_control == RateControlMode::constant_bitrate && bit_rate <= 0)
    errors.push_back("CBR needs a positive bit_rate");
  if (errors.empty()) {
    const LevelLimits* level = choose_level(*this);
    if (level == nullptr) {
      const double fps = static_cast<double>(fps_numerator) / fps_denominator;
      errors.push_back("no MPEG-2 Main Profile level (up to High: 1920x1152, 62668800 luma samples/s, 80 Mbit/s, "
                       "VBV 9781248 bits) holds " + std::to_string(width) + "x" + std::to_string(height) + " at " +
                       std::to_string(fps) + " fps and " + std::to_string(peak_bit_rate(*this)) + " bit/s");
    } else if (mpeg1 && peak_bit_rate(*this) > level->max_bit_rate) {
      errors.push_back("bit rate exceeds what the MPEG-1 sequence header can carry (104857200 bit/s)");
    } else if (rate_control == RateControlMode::constant_bitrate) {
      const int macroblocks = round_up_16(width) / 16 * (round_up_16(height) / 16);
      const std::int64_t vbv = vbv_buffer_bits > 0 ? vbv_buffer_bits : std::min(level->max_vbv_bits, bit_rate);
      // An I-picture coded with DC only still costs about 64 bits per macroblock.
      if (vbv < 64 * macroblocks)
        errors.push_back("VBV buffer of " + std::to_string(vbv) + " bits cannot hold a minimal I-picture of " +
                         std::to_string(64 * macroblocks) + " bits");
      std::int64_t lowest = bit_rate;
      for (std::int64_t rate : bitrate_schedule) lowest = std::min(lowest, rate);
      const double fps = static_cast<double>(fps_numerator) / fps_denominator;
      if (lowest / fps * gop_size < 64.0 * macroblocks)
        errors.push_back("bit rate " + std::to_string(lowest) + " bit/s is too low to code one minimal I-picture per GOP");
    }
  }
  return errors;
}

// =======================================================================================

struct MpegEncoder::Impl {
  struct PendingFrame {
    int display = 0;
    char type = 'I';
    std::shared_ptr<const image::YuvFrame> source;
    std::shared_ptr<Frame> padded;
    std::shared_ptr<const camera::MotionSource> motion;
    std::shared_ptr<const QuantiserMap> quantiser_map;
    std::shared_ptr<const LumaDct> luma_dct;
  };
  struct Anchor {
    int display = 0;
    std::shared_ptr<Frame> reconstruction;
    std::shared_ptr<const camera::MotionSource> motion;
  };
  struct PictureJob {
    const PendingFrame* frame = nullptr;
    char type = 'I';
    const Frame* forward_reference = nullptr;
    const Frame* backward_reference = nullptr;
    const camera::SampledMotionField* forward_field = nullptr;
    const camera::SampledMotionField* backward_field = nullptr;
    bool starts_gop = false;
    int gop_first_display = 0;
    bool backward_only = false;  // leading B-pictures of a closed GOP
  };
  struct PictureResult {
    std::vector<std::uint8_t> bytes;
    std::shared_ptr<Frame> reconstruction;
    double mean_qscale = 0;
    bool repeated = false;  // a repeat of the reference (the VBV afforded nothing more)
    EncoderStatistics counts;
  };

  EncoderSettings settings;
  const LevelLimits* level = nullptr;
  int coded_width = 0, coded_height = 0;
  int macroblocks_x = 0, macroblocks_y = 0;
  bool mpeg1 = false;
  bool nonlinear = false;
  QuantiserMatrix intra_matrix{}, non_intra_matrix{};
  bool custom_intra = false, custom_non_intra = false;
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
    level = choose_level(settings);
    coded_width = round_up_16(settings.width);
    coded_height = round_up_16(settings.height);
    macroblocks_x = coded_width / 16;
    macroblocks_y = coded_height / 16;
    intra_matrix = settings.intra_matrix.value_or(kDefaultIntraMatrix);
    non_intra_matrix = settings.non_intra_matrix.value_or(kDefaultNonIntraMatrix);
    custom_intra = intra_matrix != kDefaultIntraMatrix;
    custom_non_intra = non_intra_matrix != kDefaultNonIntraMatrix;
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

  std::shared_ptr<LumaDct> luma_dct_of(const Frame& frame, int display, int quantiser_scale) {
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
      frame.motion->toward_rows(reference.display, kMotionRowStep, reference.motion.get(), *field);
      // summarise_field reads the rows it asked for by their position in these arrays.
      const std::size_t samples = static_cast<std::size_t>(field->width) * field->rows();
      if (field->row_step != kMotionRowStep || field->dx.size() != samples || field->dy.size() != samples ||
          field->valid.size() != samples)
        throw std::invalid_argument("MpegEncoder: the motion of frame " + std::to_string(frame.display) + " toward " +
                                    std::to_string(reference.display) + " is not every " +
                                    std::to_string(kMotionRowStep) + "th row of the picture");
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
    frame.padded = pad_frame(frame.source, coded_width, coded_height, frame_pool);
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
      end.put_start_code(kSequenceEndCode);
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
    picture.psnr_y = luma_psnr(*job.frame->source, *coded.reconstruction);
    picture.bytes = std::move(coded.bytes);
    ++coded_count;
    statistics.intra_macroblocks += coded.counts.intra_macroblocks;
    statistics.forward_macroblocks += coded.counts.forward_macroblocks;
    statistics.backward_macroblocks += coded.counts.backward_macroblocks;
    statistics.bidirectional_macroblocks += coded.counts.bidirectional_macroblocks;
    statistics.skipped_macroblocks += coded.counts.skipped_macroblocks;
    statistics.picture_bits.push_back(static_cast<std::int64_t>(picture.bytes.size()) * 8);
    result.reconstructions.push_back(crop_frame(*coded.reconstruction, settings.width, settings.height));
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

  // Declared below: the picture coder proper.
  PictureResult code_picture_at(const PictureJob& job, int quantiser_scale, int vbv_delay,
                                CodingEffort effort = CodingEffort::full);
  void write_sequence_header(BitWriter& out) const;
  void write_gop_header(BitWriter& out, int first_display, bool closed) const;
};

// =======================================================================================
// Headers

void MpegEncoder::Impl::write_sequence_header(BitWriter& out) const {
  const bool vbr = !cbr();
  const std::int64_t nominal_rate = vbr ? (mpeg1 ? 0 : level->max_bit_rate) : peak_bit_rate(settings);
  const std::int64_t rate_units = vbr && mpeg1 ? 0x3FFFF : (nominal_rate + 399) / 400;
  const std::int64_t vbv_units = (vbv_bits + 16383) / 16384;

  out.put_start_code(kSequenceHeaderCode);
  out.put(settings.width & 0xFFF, 12);
  out.put(settings.height & 0xFFF, 12);
  out.put(1, 4);  // square samples (MPEG-2 aspect_ratio_information 1, MPEG-1 pel aspect 1.0)
  out.put(frame_rate_code(settings.fps_numerator, settings.fps_denominator), 4);
  out.put(static_cast<std::uint32_t>(rate_units & 0x3FFFF), 18);
  out.put(1, 1);  // marker
  out.put(static_cast<std::uint32_t>(vbv_units & 0x3FF), 10);
  out.put(0, 1);  // constrained_parameters_flag
  auto put_matrix = [&](bool custom, const QuantiserMatrix& matrix) {
    out.put(custom ? 1 : 0, 1);
    if (custom)
      for (int i = 0; i < 64; ++i) out.put(matrix[kZigzagScan[i]], 8);
  };
  put_matrix(custom_intra, intra_matrix);
  put_matrix(custom_non_intra, non_intra_matrix);

  if (!mpeg1) {
    out.put_start_code(kExtensionStartCode);
    out.put(1, 4);  // sequence extension
    out.put(static_cast<std::uint32_t>(level->profile_and_level), 8);
    out.put(1, 1);  // progressive_sequence
    out.put(1, 2);  // chroma_format 4:2:0
    out.put((settings.width >> 12) & 3, 2);
    out.put((settings.height >> 12) & 3, 2);
    out.put(static_cast<std::uint32_t>((rate_units >> 18) & 0xFFF), 12);
    out.put(1, 1);  // marker
    out.put(static_cast<std::uint32_t>((vbv_units >> 10) & 0xFF), 8);
    out.put(settings.anchor_distance == 1 ? 1 : 0, 1);  // low_delay
    out.put(0, 2);  // frame_rate_extension_n
    out.put(0, 5);  // frame_rate_extension_d
  }
}

void MpegEncoder::Impl::write_gop_header(BitWriter& out, int first_display, bool closed) const {
  // time_code of the GOP's first picture in display order (non-drop-frame).
  const int rounded_fps = static_cast<int>(std::lround(frame_rate()));
  first_display -= first_frame;
  const std::int64_t seconds_total = first_display / rounded_fps;
  out.put_start_code(kGroupStartCode);
  out.put(0, 1);  // drop_frame_flag
  out.put(static_cast<std::uint32_t>((seconds_total / 3600) % 24), 5);
  out.put(static_cast<std::uint32_t>((seconds_total / 60) % 60), 6);
  out.put(1, 1);  // marker
  out.put(static_cast<std::uint32_t>(seconds_total % 60), 6);
  out.put(static_cast<std::uint32_t>(first_display % rounded_fps), 6);
  out.put(closed ? 1 : 0, 1);
  out.put(0, 1);  // broken_link
}

// =======================================================================================
// The picture coder: macroblock decisions from renderer motion, then slices.

namespace {

struct CandidateList {
  std::array<MotionVector, 8> vectors;
  int count = 0;
  void add(const MotionVector& v) {
    for (int i = 0; i < count; ++i)
      if (vectors[i] == v) return;
    if (count < static_cast<int>(vectors.size())) vectors[count++] = v;
  }
};

// Nearest half-pel (ties upward); inlines to one rounding instruction, unlike lround.
inline int round_half_pel(float pixels) { return static_cast<int>(std::floor(pixels * 2.0f + 0.5f)); }

// Median, mean and dominant half-pel vector of the valid pixels of one macroblock.
struct FieldSummary {
  bool any = false;
  MotionVector median, mean, dominant;
};

// Element `rank` of the sorted values, by counting when their range is small.
int value_of_rank(int* values, int count, int rank, int low, int high) {
  if (high - low < 64) {
    std::array<std::uint16_t, 64> histogram{};
    for (int i = 0; i < count; ++i) ++histogram[values[i] - low];
    int seen = 0;
    for (int bin = 0; bin < 64; ++bin) {
      seen += histogram[bin];
      if (seen > rank) return low + bin;
    }
  }
  std::nth_element(values, values + rank, values + count);
  return values[rank];
}

FieldSummary summarise_field(const camera::SampledMotionField& field, int mb_x, int mb_y) {
  alignas(32) std::array<int, 256> xs, ys;
  alignas(32) std::array<std::uint8_t, 256> valid;
  int pixels = 0, count = 0;
  float sum_x = 0, sum_y = 0;
  int low_x = 1 << 30, high_x = -(1 << 30), low_y = 1 << 30, high_y = -(1 << 30);
  const int x_begin = mb_x * 16, x_end = std::min(field.width, x_begin + 16);
  const int y_end = std::min(field.height, mb_y * 16 + 16);
  const int row_length = x_end - x_begin;
#if defined(__AVX2__) && defined(__FMA__)
  // Whole 16-pixel rows (every macroblock but those at a ragged right edge) go 8 lanes at a
  // time; invalid pixels are masked out of every sum. Fixed order, so still deterministic.
  __m256 vector_sum_x = _mm256_setzero_ps(), vector_sum_y = _mm256_setzero_ps();
  __m256i vector_low_x = _mm256_set1_epi32(1 << 30), vector_high_x = _mm256_set1_epi32(-(1 << 30));
  __m256i vector_low_y = vector_low_x, vector_high_y = vector_high_x;
  const bool whole_rows = row_length == 16;
#else
  const bool whole_rows = false;
#endif
  for (int y = mb_y * 16; y < y_end; y += kMotionRowStep) {
    const std::size_t row = static_cast<std::size_t>(y / kMotionRowStep) * field.width + x_begin;
    const float* dx = field.dx.data() + row;
    const float* dy = field.dy.data() + row;
    const std::uint8_t* flags = field.valid.data() + row;
#if defined(__AVX2__) && defined(__FMA__)
    if (whole_rows) {
      const __m128i flag_bytes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(flags));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(valid.data() + pixels), flag_bytes);
      for (int half = 0; half < 2; ++half) {
        const __m256i flag_lanes = _mm256_cvtepu8_epi32(half ? _mm_srli_si128(flag_bytes, 8) : flag_bytes);
        const __m256i mask = _mm256_cmpgt_epi32(flag_lanes, _mm256_setzero_si256());
        const __m256 fx = _mm256_loadu_ps(dx + 8 * half), fy = _mm256_loadu_ps(dy + 8 * half);
        const __m256 two = _mm256_set1_ps(2.f), half_pel = _mm256_set1_ps(0.5f);
        const __m256i limit = _mm256_set1_epi32(32767), negative_limit = _mm256_set1_epi32(-32767);
        __m256i hx = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmadd_ps(fx, two, half_pel)));
        __m256i hy = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmadd_ps(fy, two, half_pel)));
        hx = _mm256_max_epi32(_mm256_min_epi32(hx, limit), negative_limit);
        hy = _mm256_max_epi32(_mm256_min_epi32(hy, limit), negative_limit);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(xs.data() + pixels + 8 * half), hx);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(ys.data() + pixels + 8 * half), hy);
        const __m256 float_mask = _mm256_castsi256_ps(mask);
        vector_sum_x = _mm256_add_ps(vector_sum_x, _mm256_and_ps(float_mask, fx));
        vector_sum_y = _mm256_add_ps(vector_sum_y, _mm256_and_ps(float_mask, fy));
        vector_low_x = _mm256_min_epi32(vector_low_x, _mm256_blendv_epi8(_mm256_set1_epi32(1 << 30), hx, mask));
        vector_high_x = _mm256_max_epi32(vector_high_x, _mm256_blendv_epi8(_mm256_set1_epi32(-(1 << 30)), hx, mask));
        vector_low_y = _mm256_min_epi32(vector_low_y, _mm256_blendv_epi8(_mm256_set1_epi32(1 << 30), hy, mask));
        vector_high_y = _mm256_max_epi32(vector_high_y, _mm256_blendv_epi8(_mm256_set1_epi32(-(1 << 30)), hy, mask));
        count += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_ps(float_mask)));
      }
      pixels += 16;
      continue;
    }
#endif
    for (int x = 0; x < row_length; ++x) {
      const int hx = std::clamp(round_half_pel(dx[x]), -32767, 32767);
      const int hy = std::clamp(round_half_pel(dy[x]), -32767, 32767);
      const bool ok = flags[x] != 0;
      xs[pixels + x] = hx;
      ys[pixels + x] = hy;
      valid[pixels + x] = ok;
      if (!ok) continue;
      sum_x += dx[x];
      sum_y += dy[x];
      ++count;
      low_x = std::min(low_x, hx);
      high_x = std::max(high_x, hx);
      low_y = std::min(low_y, hy);
      high_y = std::max(high_y, hy);
    }
    pixels += row_length;
  }
#if defined(__AVX2__) && defined(__FMA__)
  if (whole_rows) {
    alignas(32) float lanes_x[8], lanes_y[8];
    alignas(32) int lows_x[8], highs_x[8], lows_y[8], highs_y[8];
    _mm256_store_ps(lanes_x, vector_sum_x);
    _mm256_store_ps(lanes_y, vector_sum_y);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lows_x), vector_low_x);
    _mm256_store_si256(reinterpret_cast<__m256i*>(highs_x), vector_high_x);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lows_y), vector_low_y);
    _mm256_store_si256(reinterpret_cast<__m256i*>(highs_y), vector_high_y);
    for (int lane = 0; lane < 8; ++lane) {
      sum_x += lanes_x[lane];
      sum_y += lanes_y[lane];
      low_x = std::min(low_x, lows_x[lane]);
      high_x = std::max(high_x, highs_x[lane]);
      low_y = std::min(low_y, lows_y[lane]);
      high_y = std::max(high_y, highs_y[lane]);
    }
  }
#endif
  FieldSummary summary;
  if (count == 0) return summary;
  summary.any = true;
  summary.mean = {round_half_pel(sum_x / count), round_half_pel(sum_y / count)};
  if (low_x == high_x && low_y == high_y) {
    summary.median = summary.dominant = {low_x, low_y};
    return summary;
  }
  constexpr int kSide = 16;
#if defined(__AVX2__)
  if (high_x - low_x <= 1 && high_y - low_y <= 1 && pixels % 8 == 0) {
    // At most 2x2 distinct vectors (the common case of smooth motion): bit masks of
    // "x is the larger value", "y is the larger value" and "valid", then each bin's count
    // is one popcount.
    const __m256i larger_x = _mm256_set1_epi32(high_x), larger_y = _mm256_set1_epi32(high_y);
    int bins[2][2] = {};
    for (int i = 0; i < pixels; i += 8) {
      const __m256i x = _mm256_load_si256(reinterpret_cast<const __m256i*>(xs.data() + i));
      const __m256i y = _mm256_load_si256(reinterpret_cast<const __m256i*>(ys.data() + i));
      const __m256i flags = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(valid.data() + i)));
      const unsigned ok = static_cast<unsigned>(
          _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(flags, _mm256_setzero_si256()))));
      const unsigned right = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(x, larger_x))));
      const unsigned down = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(y, larger_y))));
      bins[0][0] += __builtin_popcount(ok & ~right & ~down);
      bins[0][1] += __builtin_popcount(ok & right & ~down);
      bins[1][0] += __builtin_popcount(ok & ~right & down);
      bins[1][1] += __builtin_popcount(ok & right & down);
    }
    if (high_x == low_x) bins[0][0] += bins[0][1], bins[1][0] += bins[1][1], bins[0][1] = bins[1][1] = 0;
    if (high_y == low_y) bins[0][0] += bins[1][0], bins[0][1] += bins[1][1], bins[1][0] = bins[1][1] = 0;
    int best = -1;
    for (int by = 0; by < 2; ++by)
      for (int bx = 0; bx < 2; ++bx)
        if (bins[by][bx] > best) {  // ties: the first bin (smallest y, then x), as below
          best = bins[by][bx];
          summary.dominant = {low_x + bx, low_y + by};
        }
    const int left_column = bins[0][0] + bins[1][0], top_row = bins[0][0] + bins[0][1];
    summary.median = {left_column > count / 2 ? low_x : high_x, top_row > count / 2 ? low_y : high_y};
    return summary;
  }
#endif
  if (high_x - low_x < kSide && high_y - low_y < kSide) {
    // The usual case, a smooth field: every valid vector is a bin of one 16x16 histogram
    // (invalid pixels go to a spare bin), from which the dominant vector and both medians
    // follow. Four interleaved histograms keep runs of equal vectors from serialising on
    // one counter.
    alignas(32) std::array<std::array<std::uint16_t, kSide * kSide + 16>, 4> votes{};
    for (int at = 0; at < pixels; ++at) {
      const int key = valid[at] ? (ys[at] - low_y) * kSide + (xs[at] - low_x) : kSide * kSide;
      ++votes[at & 3][key];
    }
    std::array<int, kSide> column_counts{}, row_counts{};
    int best_key = 0;
#if defined(__AVX2__)
    // One histogram row (16 x-bins of uint16) per register: column counts are the sum of the
    // rows, row counts their horizontal sums, the peak the first bin equal to the maximum.
    __m256i rows[kSide];
    __m256i columns = _mm256_setzero_si256(), peak = _mm256_setzero_si256();
    for (int y = 0; y < kSide; ++y) {
      auto load = [&](int lane) { return _mm256_load_si256(reinterpret_cast<const __m256i*>(votes[lane].data() + y * kSide)); };
      rows[y] = _mm256_add_epi16(_mm256_add_epi16(load(0), load(1)), _mm256_add_epi16(load(2), load(3)));
      columns = _mm256_add_epi16(columns, rows[y]);
      peak = _mm256_max_epu16(peak, rows[y]);
      const __m256i pairs = _mm256_madd_epi16(rows[y], _mm256_set1_epi16(1));
      __m128i sum = _mm_add_epi32(_mm256_castsi256_si128(pairs), _mm256_extracti128_si256(pairs, 1));
      sum = _mm_add_epi32(sum, _mm_shuffle_epi32(sum, 0b01001110));
      sum = _mm_add_epi32(sum, _mm_shuffle_epi32(sum, 0b10110001));
      row_counts[y] = _mm_cvtsi128_si32(sum);
    }
    alignas(32) std::uint16_t lanes[kSide];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), columns);
    for (int x = 0; x < kSide; ++x) column_counts[x] = lanes[x];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), peak);
    const std::uint16_t best = *std::max_element(lanes, lanes + kSide);
    const __m256i wanted = _mm256_set1_epi16(static_cast<short>(best));
    for (int y = 0; y < kSide; ++y) {
      const unsigned hits = static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(rows[y], wanted)));
      if (hits != 0) {  // ties: the first bin (smallest y, then x)
        best_key = y * kSide + __builtin_ctz(hits) / 2;
        break;
      }
    }
#else
    int best = -1;
    for (int key = 0; key < kSide * kSide; ++key) {
      const int n = votes[0][key] + votes[1][key] + votes[2][key] + votes[3][key];
      column_counts[key % kSide] += n;
      row_counts[key / kSide] += n;
      if (n > best) {  // ties: the first bin (smallest y, then x)
        best = n;
        best_key = key;
      }
    }
#endif
    summary.dominant = {low_x + best_key % kSide, low_y + best_key / kSide};
    auto median_of = [&](const std::array<int, kSide>& counts, int low) {
      int seen = 0;
      for (int bin = 0; bin < kSide; ++bin) {
        seen += counts[bin];
        if (seen > count / 2) return low + bin;
      }
      return low + kSide - 1;
    };
    summary.median = {median_of(column_counts, low_x), median_of(row_counts, low_y)};
    return summary;
  }
  if (count < pixels) {
    int kept = 0;
    for (int i = 0; i < pixels; ++i)
      if (valid[i]) {
        xs[kept] = xs[i];
        ys[kept] = ys[i];
        ++kept;
      }
  }
  // Wide spread: the peak within +-7 half-pels of the mean (two objects' vectors apart).
  // Dominant first: value_of_rank may reorder the arrays.
  std::array<std::uint16_t, kSide * kSide> votes{};
  int best = 0;
  const int origin_x = summary.mean.x - kSide / 2 + 1;
  const int origin_y = summary.mean.y - kSide / 2 + 1;
  summary.dominant = summary.mean;
  for (int i = 0; i < count; ++i) {
    const int ox = xs[i] - origin_x, oy = ys[i] - origin_y;
    if (ox < 0 || oy < 0 || ox >= kSide || oy >= kSide) continue;
    const int n = ++votes[oy * kSide + ox];
    if (n > best) {
      best = n;
      summary.dominant = {xs[i], ys[i]};
    }
  }
  summary.median = {value_of_rank(xs.data(), count, count / 2, low_x, high_x),
                    value_of_rank(ys.data(), count, count / 2, low_y, high_y)};
  return summary;
}

// Table B.10 length plus the sign bit, by magnitude 1..16: the mode decisions' vector cost.
// Built on first use, like coefficient_codes() below.
const std::array<int, 17>& motion_code_bits() {
  static const std::array<int, 17> bits = [] {
    std::array<int, 17> table{};
    for (int magnitude = 1; magnitude <= 16; ++magnitude) table[magnitude] = motion_code_magnitude_code(magnitude).length + 1;
    return table;
  }();
  return bits;
}

// Table B.14/B.15 codes by (run, |level|), looked up inline in the coefficient loop.
struct CoefficientCodes {
  static constexpr int kRuns = 32, kLevels = 41;
  std::array<std::array<VlcCode, kRuns * kLevels>, 2> codes{};
  CoefficientCodes() {
    for (int table = 0; table < 2; ++table)
      for (int run = 0; run < kRuns; ++run)
        for (int level = 1; level < kLevels; ++level)
          codes[table][run * kLevels + level] =
              dct_coefficient_code(table == 0 ? CoefficientTable::zero : CoefficientTable::one, run, level);
  }
  VlcCode find(CoefficientTable table, int run, int magnitude) const {
    if (run >= kRuns || magnitude >= kLevels) return {};
    return codes[table == CoefficientTable::zero ? 0 : 1][run * kLevels + magnitude];
  }
};
// Built on first use: vlc_tables.cpp's own tables are dynamically initialised, in an order
// relative to this file's that the language leaves open.
const CoefficientCodes& coefficient_codes() {
  static const CoefficientCodes codes;
  return codes;
}

// The rate-distortion quantiser's view of the same tables: bits of (run, |level|) with the
// sign, for every run a block can have, the escape's length where only an escape codes it,
// and the first coefficient's short code of (0, 1) in its own table: one load per lookup,
// no branch, in trim_levels' loop. Per table, standard (escape length) and "first coded".
struct CoefficientBits {
  static constexpr int kRuns = 64, kLevels = CoefficientCodes::kLevels;
  using Table = std::array<std::uint8_t, kRuns * kLevels>;
  std::array<std::array<std::array<Table, 2>, 2>, 2> bits{};  // [table][mpeg1][first_coded]
  CoefficientBits() {
    const CoefficientCodes& codes = coefficient_codes();
    for (int table = 0; table < 2; ++table)
      for (int mpeg1 = 0; mpeg1 < 2; ++mpeg1)
        for (int first = 0; first < 2; ++first)
          for (int run = 0; run < kRuns; ++run)
            for (int level = 1; level < kLevels; ++level) {
              const VlcCode code = codes.find(table == 0 ? CoefficientTable::zero : CoefficientTable::one, run, level);
              // Escapes: MPEG-2's 24 bits; MPEG-1's 20 (|level| <= 127, all of this table).
              int length = code.length == 0 ? (mpeg1 ? 20 : 24) : code.length + 1;
              if (first && run == 0 && level == 1) length = 2;
              bits[table][mpeg1][first][run * kLevels + level] = static_cast<std::uint8_t>(length);
            }
  }
};
const CoefficientBits& coefficient_bit_counts() {
  static const CoefficientBits bits;
  return bits;
}

#if defined(__AVX512BW__)
// permutex2var indices that put 64 natural-order int16 levels (two registers) in scan order.
struct ScanIndices {
  __m512i first_half, second_half;
  ScanIndices() {
    alignas(64) std::int16_t indices[64];
    for (int i = 0; i < 64; ++i) indices[i] = kZigzagScan[i];
    first_half = _mm512_load_si512(indices);
    second_half = _mm512_load_si512(indices + 32);
  }
};
const ScanIndices kScanIndices;
#endif

// Sum of squares of a contiguous 8x8 residual.
inline int residual_energy(const std::int16_t* residual) {
#if defined(__AVX2__)
  __m256i sum = _mm256_setzero_si256();
  for (int i = 0; i < 64; i += 16) {
    const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(residual + i));
    sum = _mm256_add_epi32(sum, _mm256_madd_epi16(r, r));
  }
  __m128i folded = _mm_add_epi32(_mm256_castsi256_si128(sum), _mm256_extracti128_si256(sum, 1));
  folded = _mm_add_epi32(folded, _mm_shuffle_epi32(folded, 0b01001110));
  folded = _mm_add_epi32(folded, _mm_shuffle_epi32(folded, 0b10110001));
  return _mm_cvtsi128_si32(folded);
#else
  int sum = 0;
  for (int i = 0; i < 64; ++i) sum += residual[i] * residual[i];
  return sum;
#endif
}

// Bit `scan` set where the level at zigzag position `scan` is nonzero.
inline std::uint64_t nonzero_in_scan_order(const std::int16_t* levels) {
#if defined(__AVX512BW__)
  const __m512i low = _mm512_loadu_si512(levels), high = _mm512_loadu_si512(levels + 32);
  const __m512i first_half = _mm512_permutex2var_epi16(low, kScanIndices.first_half, high);
  const __m512i second_half = _mm512_permutex2var_epi16(low, kScanIndices.second_half, high);
  return static_cast<std::uint64_t>(_mm512_test_epi16_mask(first_half, first_half)) |
         (static_cast<std::uint64_t>(_mm512_test_epi16_mask(second_half, second_half)) << 32);
#else
  std::uint64_t coded = 0;
  for (int scan = 0; scan < 64; ++scan)
    if (levels[kZigzagScan[scan]] != 0) coded |= std::uint64_t{1} << scan;
  return coded;
#endif
}

// The picture coder for one picture; it owns the slice-level state of the syntax.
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

  PictureCoder(const Context& context, char type, const Frame& source, const LumaDct* source_dct,
               const Frame* forward_reference, const Frame* backward_reference,
               const camera::SampledMotionField* forward_field, const camera::SampledMotionField* backward_field,
               const std::vector<int>& macroblock_qscale, CodingEffort effort, std::shared_ptr<Frame> reconstruction)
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
  void decide() {
    int forward_low = 0, forward_high = 0, backward_low = 0, backward_high = 0;
    int forward_low_y = 0, forward_high_y = 0, backward_low_y = 0, backward_high_y = 0;
    for (int mb_y = 0; mb_y < c_.macroblocks_y; ++mb_y)
      for (int mb_x = 0; mb_x < c_.macroblocks_x; ++mb_x) {
        MacroblockChoice& choice = choices_[index(mb_x, mb_y)];
        if (mb_x == 0) predictor_[0] = predictor_[1] = MotionVector{};  // slice start
        choice = decide_macroblock(mb_x, mb_y);
        // Track what the coder's motion vector predictors will be (§7.6.3.4).
        if (choice.mode == MacroblockMode::intra) predictor_[0] = predictor_[1] = MotionVector{};
        if (uses_forward(choice.mode)) predictor_[0] = choice.forward;
        if (uses_backward(choice.mode)) predictor_[1] = choice.backward;
        if (uses_forward(choice.mode)) {
          forward_low = std::min(forward_low, choice.forward.x);
          forward_high = std::max(forward_high, choice.forward.x);
          forward_low_y = std::min(forward_low_y, choice.forward.y);
          forward_high_y = std::max(forward_high_y, choice.forward.y);
        }
        if (uses_backward(choice.mode)) {
          backward_low = std::min(backward_low, choice.backward.x);
          backward_high = std::max(backward_high, choice.backward.x);
          backward_low_y = std::min(backward_low_y, choice.backward.y);
          backward_high_y = std::max(backward_high_y, choice.backward.y);
        }
      }
    forward_f_code_[0] = f_code_for(forward_low, forward_high);
    forward_f_code_[1] = f_code_for(forward_low_y, forward_high_y);
    backward_f_code_[0] = f_code_for(backward_low, backward_high);
    backward_f_code_[1] = f_code_for(backward_low_y, backward_high_y);
    if (c_.mpeg1) {
      // MPEG-1 has one f_code per direction for both components.
      forward_f_code_[0] = forward_f_code_[1] = std::max(forward_f_code_[0], forward_f_code_[1]);
    }
  }

  const std::array<int, 2>& forward_f_code() const { return forward_f_code_; }
  const std::array<int, 2>& backward_f_code() const { return backward_f_code_; }

  // Phase 2: slices into `out`, reconstruction alongside. Slices are independent in the
  // syntax (predictors reset at each), so rows are coded in parallel into their own writers
  // and joined in order: the same bytes on any thread count.
  void code_slices(BitWriter& out) {
    std::vector<SliceOutput> slices(static_cast<std::size_t>(c_.macroblocks_y));
    tbb::parallel_for(0, c_.macroblocks_y, [&](int mb_y) { code_slice(slices[mb_y], mb_y); });
    std::int64_t slice_bytes = 0;
    for (const SliceOutput& slice : slices) slice_bytes += slice.writer.bits_written() / 8 + 1;
    out.reserve_additional(static_cast<std::size_t>(slice_bytes));  // one allocation, not a doubling series
    for (SliceOutput& slice : slices) {
      out.append_bytes(slice.writer.take_bytes());
      qscale_sum_ += slice.qscale_sum;
      qscale_count_ += slice.qscale_count;
      counts_.intra_macroblocks += slice.counts.intra_macroblocks;
      counts_.forward_macroblocks += slice.counts.forward_macroblocks;
      counts_.backward_macroblocks += slice.counts.backward_macroblocks;
      counts_.bidirectional_macroblocks += slice.counts.bidirectional_macroblocks;
      counts_.skipped_macroblocks += slice.counts.skipped_macroblocks;
    }
  }

  std::shared_ptr<Frame> reconstruction() const { return reconstruction_; }
  double mean_qscale() const { return qscale_count_ > 0 ? qscale_sum_ / qscale_count_ : 0.0; }
  const EncoderStatistics& counts() const { return counts_; }

 private:
  std::size_t index(int mb_x, int mb_y) const { return static_cast<std::size_t>(mb_y) * c_.macroblocks_x + mb_x; }

  // Legal half-pel range keeping the 16x16 prediction inside the padded reference and
  // within the level's f_code.
  void vector_bounds(int mb_x, int mb_y, MotionVector& low, MotionVector& high) const {
    const int range_x = 16 << (c_.max_f_code_horizontal - 1);
    const int range_y = 16 << (c_.max_f_code_vertical - 1);
    low.x = std::max(-2 * mb_x * 16, -range_x);
    high.x = std::min(2 * (c_.macroblocks_x * 16 - 16 - mb_x * 16), range_x - 1);
    low.y = std::max(-2 * mb_y * 16, -range_y);
    high.y = std::min(2 * (c_.macroblocks_y * 16 - 16 - mb_y * 16), range_y - 1);
  }

  int luma_sad(const Frame& reference, int mb_x, int mb_y, const MotionVector& v) {
    const std::uint8_t* original = source_.y.at(mb_x * 16, mb_y * 16);
    const std::uint8_t* position = reference.y.at(mb_x * 16 + (v.x >> 1), mb_y * 16 + (v.y >> 1));
    return sad_prediction_16x16(original, source_.y.width, position, reference.y.width, v.x & 1, v.y & 1);
  }

  // Best vector toward one reference among the renderer-derived candidates.
  MotionVector best_vector(const Frame& reference, const camera::SampledMotionField* field, int mb_x, int mb_y,
                           bool backward, int& best_cost) {
    // One macroblock's bounds for all its candidates and probes.
    MotionVector low, high;
    vector_bounds(mb_x, mb_y, low, high);
    auto clamped = [&](const MotionVector& v) {
      return MotionVector{std::clamp(v.x, low.x, high.x), std::clamp(v.y, low.y, high.y)};
    };
    CandidateList candidates;
    if (field != nullptr) {
      const FieldSummary summary = summarise_field(*field, mb_x, mb_y);
      if (summary.any) {
        candidates.add(clamped(summary.dominant));
        candidates.add(clamped(summary.median));
        candidates.add(clamped(summary.mean));
      }
    }
    candidates.add({0, 0});
    auto neighbour = [&](int x, int y) {
      if (x < 0 || y < 0 || x >= c_.macroblocks_x) return;
      const MacroblockChoice& other = choices_[index(x, y)];
      if (!backward && uses_forward(other.mode)) candidates.add(clamped(other.forward));
      if (backward && uses_backward(other.mode)) candidates.add(clamped(other.backward));
    };
    neighbour(mb_x - 1, mb_y);
    neighbour(mb_x, mb_y - 1);
    neighbour(mb_x + 1, mb_y - 1);
    const int evaluated = std::min(candidates.count, c_.settings->motion_candidates);
    const MotionVector& predictor = predictor_[backward ? 1 : 0];
    const int lambda = lambda_for(mb_x, mb_y);
    auto cost_of = [&](const MotionVector& v) { return luma_sad(reference, mb_x, mb_y, v) + lambda * vector_bits(v, predictor); };
    MotionVector best = candidates.vectors[0];
    best_cost = cost_of(best);
    for (int i = 1; i < evaluated; ++i) {
      const int cost = cost_of(candidates.vectors[i]);
      if (cost < best_cost) {
        best_cost = cost;
        best = candidates.vectors[i];
      }
    }
    // Renderer vectors are exact: a near-perfect match gains nothing from its neighbours.
    if (c_.settings->half_pel_refinement && best_cost > kRefinementThreshold) {
      // The four axis neighbours, then the diagonal between the better of each pair when both
      // axes improved: five probes instead of eight, nearly the same vectors.
      const MotionVector centre = best;
      const int centre_cost = best_cost;
      int step[2] = {0, 0};
      for (int axis = 0; axis < 2; ++axis) {
        int axis_best = centre_cost;
        for (int direction : {-1, 1}) {
          const MotionVector probe =
              clamped({centre.x + (axis == 0 ? direction : 0), centre.y + (axis == 1 ? direction : 0)});
          if (probe == centre) continue;
          const int cost = cost_of(probe);
          if (cost < axis_best) {
            axis_best = cost;
            step[axis] = direction;
          }
          if (cost < best_cost) {
            best_cost = cost;
            best = probe;
          }
        }
      }
      if (step[0] != 0 && step[1] != 0) {
        const MotionVector probe = clamped({centre.x + step[0], centre.y + step[1]});
        const int cost = cost_of(probe);
        if (cost < best_cost) {
          best_cost = cost;
          best = probe;
        }
      }
    }
    return best;
  }

  static constexpr std::size_t kSliceBytesReserved = 4096;
  static constexpr int kRefinementThreshold = 2 * 256;  // SAD: two code values per sample
  // Bits a coded macroblock spends besides its coefficients when it could have been skipped
  // instead: address increment, macroblock_type, coded_block_pattern (typical lengths).
  static constexpr int kCodedHeaderBits = 8;
  static constexpr int kTransformSkipActivity = 10;

  // Rate term of the mode decisions: SAD units per bit, growing with the quantiser step.
  int lambda_for(int mb_x, int mb_y) const { return std::max(1, macroblock_qscale_[index(mb_x, mb_y)] / 2); }

  // Approximate bits of a vector coded against its predictor (Table B.10 plus sign and
  // residual); exact f_code is only known once the picture's vectors are.
  static int component_bits(int delta) {
    if (delta == 0) return 1;
    const int magnitude = std::abs(delta);
    if (magnitude <= 16) return motion_code_bits()[magnitude];
    int residual = 0;
    while ((16 << residual) < magnitude) ++residual;
    return 11 + residual;
  }
  static int vector_bits(const MotionVector& v, const MotionVector& predictor) {
    return component_bits(v.x - predictor.x) + component_bits(v.y - predictor.y);
  }

  MacroblockChoice decide_macroblock(int mb_x, int mb_y) {
    MacroblockChoice choice;
    if (type_ == 'I') return choice;
    if (repeat_) {
      choice.mode = forward_reference_ != nullptr ? MacroblockMode::forward : MacroblockMode::backward;
      return choice;  // zero vectors
    }
    int best_sad = 1 << 30;
    int forward_sad = 1 << 30, backward_sad = 1 << 30;
    if (forward_reference_ != nullptr) {
      choice.forward = best_vector(*forward_reference_, forward_field_, mb_x, mb_y, false, forward_sad);
      choice.mode = MacroblockMode::forward;
      best_sad = forward_sad;
    }
    if (backward_reference_ != nullptr) {
      choice.backward = best_vector(*backward_reference_, backward_field_, mb_x, mb_y, true, backward_sad);
      if (backward_sad < best_sad) {
        best_sad = backward_sad;
        choice.mode = MacroblockMode::backward;
      }
    }
    if (forward_reference_ != nullptr && backward_reference_ != nullptr) {
      const MotionVector& f = choice.forward;
      const MotionVector& b = choice.backward;
      const int bidirectional_sad = sad_bidirectional_16x16(
          source_.y.at(mb_x * 16, mb_y * 16), source_.y.width,
          forward_reference_->y.at(mb_x * 16 + (f.x >> 1), mb_y * 16 + (f.y >> 1)), forward_reference_->y.width, f.x & 1,
          f.y & 1, backward_reference_->y.at(mb_x * 16 + (b.x >> 1), mb_y * 16 + (b.y >> 1)),
          backward_reference_->y.width, b.x & 1, b.y & 1);
      const int cost = bidirectional_sad +
                       lambda_for(mb_x, mb_y) * (vector_bits(choice.forward, predictor_[0]) +
                                                 vector_bits(choice.backward, predictor_[1]));
      if (cost < best_sad) {
        best_sad = cost;
        choice.mode = MacroblockMode::bidirectional;
      }
    }
    // The deviation is never negative: within the bias of the best prediction, intra cannot win.
    if (best_sad <= c_.settings->intra_bias) return choice;
    const int intra_cost = mean_absolute_deviation_16x16(source_.y.at(mb_x * 16, mb_y * 16), source_.y.width);
    if (intra_cost + c_.settings->intra_bias < best_sad) choice.mode = MacroblockMode::intra;
    return choice;
  }

  void predict_luma(const Frame& reference, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out) const {
    const std::uint8_t* position = reference.y.at(mb_x * 16 + (v.x >> 1), mb_y * 16 + (v.y >> 1));
    predict_block(position, reference.y.width, v.x & 1, v.y & 1, 16, 16, out, 16);
  }

  static void predict_chroma(const Plane& plane, int mb_x, int mb_y, const MotionVector& v, std::uint8_t* out) {
    // 4:2:0 chroma vectors are the luma ones halved toward zero (§7.6.3.7).
    const int cx = v.x / 2, cy = v.y / 2;
    const std::uint8_t* position = plane.at(mb_x * 8 + (cx >> 1), mb_y * 8 + (cy >> 1));
    predict_block(position, plane.width, cx & 1, cy & 1, 8, 8, out, 8);
  }

  // prediction: [0,256) luma 16x16, [256,320) cb 8x8, [320,384) cr 8x8.
  void predict_macroblock(const MacroblockChoice& choice, int mb_x, int mb_y, std::uint8_t* prediction) const {
    alignas(32) std::uint8_t other[384];
    bool first = true;
    auto from = [&](const Frame& reference, const MotionVector& v) {
      std::uint8_t* target = first ? prediction : other;
      predict_luma(reference, mb_x, mb_y, v, target);
      predict_chroma(reference.cb, mb_x, mb_y, v, target + 256);
      predict_chroma(reference.cr, mb_x, mb_y, v, target + 320);
      if (!first) average_into(prediction, 16, other, 16, 16, 24);
      first = false;
    };
    if (uses_forward(choice.mode)) from(*forward_reference_, choice.forward);
    if (uses_backward(choice.mode)) from(*backward_reference_, choice.backward);
  }

  // --- bitstream -------------------------------------------------------------------------

  void put(BitWriter& out, const VlcCode& code) { out.put(code.code, code.length); }

  void put_motion_component(BitWriter& out, int delta, int f_code) {
    const int r_size = f_code - 1;
    const int f = 1 << r_size;
    if (delta < -16 * f) delta += 32 * f;
    if (delta > 16 * f - 1) delta -= 32 * f;
    if (delta == 0) {
      put(out, motion_code_magnitude_code(0));
      return;
    }
    const int magnitude = std::abs(delta) - 1;
    put(out, motion_code_magnitude_code((magnitude >> r_size) + 1));
    out.put(delta < 0 ? 1 : 0, 1);
    if (r_size > 0) out.put(static_cast<std::uint32_t>(magnitude & (f - 1)), r_size);
  }

  void put_vector(BitWriter& out, const MotionVector& v, MotionVector& predictor, const std::array<int, 2>& f_code) {
    put_motion_component(out, v.x - predictor.x, f_code[0]);
    put_motion_component(out, v.y - predictor.y, f_code[1]);
    predictor = v;
  }

  void put_escape(BitWriter& out, int run, int level) {
    put(out, kCoefficientEscape);
    out.put(static_cast<std::uint32_t>(run), 6);
    if (!c_.mpeg1) {
      out.put(static_cast<std::uint32_t>(level) & 0xFFF, 12);
    } else if (level >= -127 && level <= 127) {
      out.put(static_cast<std::uint32_t>(level) & 0xFF, 8);
    } else if (level > 0) {
      out.put(0, 8);
      out.put(static_cast<std::uint32_t>(level), 8);
    } else {
      out.put(0x80, 8);
      out.put(static_cast<std::uint32_t>(level + 256), 8);
    }
  }

  void put_coefficient(BitWriter& out, int run, int level, bool first_coded, CoefficientTable table) {
    const int magnitude = std::abs(level);
    if (first_coded && run == 0 && magnitude == 1) {
      put(out, kFirstCoefficientRunZeroLevelOne);
      out.put(level < 0 ? 1 : 0, 1);
      return;
    }
    const VlcCode code = coefficient_codes_.find(table, run, magnitude);
    if (code.length != 0) {
      // Code and sign bit in one write.
      out.put((code.code << 1) | (level < 0 ? 1u : 0u), code.length + 1);
    } else {
      put_escape(out, run, level);
    }
  }

  // AC (or all, non-intra) coefficients in zigzag order from scan position `first`.
  void put_coefficients(BitWriter& out, const std::int16_t* levels, int first, CoefficientTable table, bool non_intra) {
    bool first_coded = non_intra;
#if defined(__AVX512BW__)
    // The levels in scan order and a bit per nonzero one: the loop visits coded
    // coefficients only, and the runs are the gaps between bits.
    alignas(64) std::int16_t scanned[64];
    const __m512i low = _mm512_loadu_si512(levels), high = _mm512_loadu_si512(levels + 32);
    const __m512i first_half = _mm512_permutex2var_epi16(low, kScanIndices.first_half, high);
    const __m512i second_half = _mm512_permutex2var_epi16(low, kScanIndices.second_half, high);
    _mm512_store_si512(scanned, first_half);
    _mm512_store_si512(scanned + 32, second_half);
    std::uint64_t coded = static_cast<std::uint64_t>(_mm512_test_epi16_mask(first_half, first_half)) |
                          (static_cast<std::uint64_t>(_mm512_test_epi16_mask(second_half, second_half)) << 32);
    coded &= ~((std::uint64_t{1} << first) - 1);
    int next = first;
    while (coded != 0) {
      const int scan = __builtin_ctzll(coded);
      coded &= coded - 1;
      put_coefficient(out, scan - next, scanned[scan], first_coded, table);
      first_coded = false;
      next = scan + 1;
    }
#else
    int run = 0;
    for (int scan = first; scan < 64; ++scan) {
      const int level = levels[kZigzagScan[scan]];
      if (level == 0) {
        ++run;
        continue;
      }
      put_coefficient(out, run, level, first_coded, table);
      first_coded = false;
      run = 0;
    }
#endif
    put(out, end_of_block_code(table));
  }

  // --- rate-distortion quantisation ---------------------------------------------------------
  // J = D + lambda R with D the squared error in the orthonormal DCT domain (the pixel-domain
  // SSD, by Parseval, up to the IDCT's rounding) and R the VLC bits.

  // Lagrange multiplier in squared code values per bit: a fraction of the flat non-intra step
  // (quantiser_scale) squared, smallest for I-pictures, whose errors every other picture of
  // the GOP inherits through prediction, largest for B-pictures, which nothing predicts from.
  // The fractions were tuned on codec_rendered_bench's three rendered sequences (BD-rate).
  static float rd_lambda(char picture_type, int quantiser_scale) {
    const float fraction = picture_type == 'I' ? 0.15f : picture_type == 'P' ? 0.21f : 0.6f;
    return fraction * static_cast<float>(quantiser_scale) * static_cast<float>(quantiser_scale);
  }

  int coefficient_bits(CoefficientTable table, int run, int magnitude, bool first_coded) const {
    if (magnitude < CoefficientBits::kLevels)
      return coefficient_bits_.bits[table == CoefficientTable::zero ? 0 : 1][c_.mpeg1 ? 1 : 0][first_coded ? 1 : 0]
                                   [run * CoefficientBits::kLevels + magnitude];
    if (!c_.mpeg1) return 24;
    return magnitude <= 127 ? 20 : 28;
  }

  // The decoder's reconstructed magnitude of a level (without mismatch control, which moves
  // coefficient 63 by one at most).
  int reconstructed_magnitude(int magnitude, int weight, int quantiser_scale, bool intra) const {
    if (magnitude == 0) return 0;
    int value = intra ? (magnitude * weight * quantiser_scale) >> 4 : ((2 * magnitude + 1) * weight * quantiser_scale) >> 5;
    if (c_.mpeg1 && value != 0) value = (value - 1) | 1;
    return value;
  }

  struct BlockCost {
    float distortion_saved = 0;  // D(all zero) - D(levels), over the coded positions
    int bits = 0;                // coefficient codes and end_of_block
  };

  // Lowers a non-intra block's levels (from the highest frequency down) wherever that lowers
  // J: a magnitude one step smaller, or a +-1 dropped and its run merged into the next
  // coefficient's. Returns the block's remaining cost.
  BlockCost trim_levels(const float* coefficients, std::int16_t* levels, const QuantiserMatrix& matrix,
                        int quantiser_scale, float lambda) const {
    constexpr int first = 0;
    constexpr bool intra = false;
    constexpr CoefficientTable table = CoefficientTable::zero;
    int positions[64];
    int count = 0;
    for (std::uint64_t coded = nonzero_in_scan_order(levels) & ~((std::uint64_t{1} << first) - 1); coded != 0;
         coded &= coded - 1)
      positions[count++] = __builtin_ctzll(coded);
    const bool non_intra = !intra;
    BlockCost cost;
    cost.bits = count > 0 || non_intra ? end_of_block_bits_[table == CoefficientTable::zero ? 0 : 1] : 0;
    // The nearest coded coefficient above the one at hand, once decided.
    int next_position = -1, next_magnitude = 0, next_bits = 0;
    for (int k = count - 1; k >= 0; --k) {
      const int position = positions[k];
      const int natural = kZigzagScan[position];
      const int magnitude = std::abs(levels[natural]);
      const int previous_end = k == 0 ? first : positions[k - 1] + 1;
      const int run = position - previous_end;
      const bool first_coded = non_intra && k == 0;
      const int bits = coefficient_bits(table, run, magnitude, first_coded);
      const float c = std::abs(coefficients[natural]);
      const float d = c - static_cast<float>(reconstructed_magnitude(magnitude, matrix[natural], quantiser_scale, intra));
      const float current = d * d;
      int kept_magnitude = magnitude;
      int kept_bits = bits;
      float kept_error = current;
      if (magnitude > 1) {
        // One step smaller never lowers the error (the quantiser rounds to the nearest level
        // or below it), so only a shorter code can pay for it.
        const int smaller_bits = coefficient_bits(table, run, magnitude - 1, first_coded);
        if (smaller_bits < bits) {
          const float e =
              c - static_cast<float>(reconstructed_magnitude(magnitude - 1, matrix[natural], quantiser_scale, intra));
          if (e * e - current + lambda * static_cast<float>(smaller_bits - bits) < 0) {
            kept_magnitude = magnitude - 1;
            kept_bits = smaller_bits;
            kept_error = e * e;
            levels[natural] = static_cast<std::int16_t>(levels[natural] > 0 ? kept_magnitude : -kept_magnitude);
          }
        }
      } else {
        // Dropping a +-1: its code goes, and the next coded coefficient's run absorbs it.
        int bits_change = -bits;
        int merged_bits = 0;
        if (next_position >= 0) {
          merged_bits = coefficient_bits(table, next_position - previous_end, next_magnitude, first_coded);
          bits_change += merged_bits - next_bits;
        }
        if (lambda * static_cast<float>(bits_change) + c * c - current < 0) {
          levels[natural] = 0;
          if (next_position >= 0) {
            cost.bits += merged_bits - next_bits;
            next_bits = merged_bits;
          }
          continue;
        }
      }
      cost.bits += kept_bits;
      cost.distortion_saved += c * c - kept_error;
      next_position = position;
      next_magnitude = kept_magnitude;
      next_bits = kept_bits;
    }
    return cost;
  }

  void put_intra_dc(BitWriter& out, int difference, bool luma) {
    const int magnitude = std::abs(difference);
    int size = 0;
    while ((1 << size) <= magnitude) ++size;
    put(out, luma ? dct_dc_size_luma_code(size) : dct_dc_size_chroma_code(size));
    if (size > 0) {
      const int bits = difference > 0 ? difference : difference + (1 << size) - 1;
      out.put(static_cast<std::uint32_t>(bits), size);
    }
  }

  struct SliceOutput {
    BitWriter writer;
    double qscale_sum = 0;
    int qscale_count = 0;
    EncoderStatistics counts;
  };

  void code_slice(SliceOutput& slice, int mb_y) {
    BitWriter& out = slice.writer;
    // Most slices fit (Sibenik at qscale 8, 4.2 Mbit/s: 0.5 KB per 512-wide row on average),
    // so the buffer does not grow through a series of reallocations and copies.
    out.reserve_additional(kSliceBytesReserved);
    const int dc_reset = 1 << (c_.settings->intra_dc_precision_bits - 1);
    int dc_predictor[3] = {dc_reset, dc_reset, dc_reset};
    MotionVector predictor[2];
    int current_code = 0;
    int previous_coded_x = -1;
    bool have_previous = false;
    MacroblockChoice previous;

    alignas(32) std::uint8_t prediction[384];
    alignas(32) std::int16_t residual[64];
    alignas(32) float coefficients[64];
    alignas(32) std::int16_t levels[6][64];
    alignas(32) std::int16_t reconstructed[64];
    const CoefficientTable intra_table =
        c_.settings->intra_vlc_format && !c_.mpeg1 ? CoefficientTable::one : CoefficientTable::zero;

    for (int mb_x = 0; mb_x < c_.macroblocks_x; ++mb_x) {
      MacroblockChoice choice = choices_[index(mb_x, mb_y)];
      const int wanted_code = nearest_quantiser_scale_code(macroblock_qscale_[index(mb_x, mb_y)], c_.nonlinear);
      const int quantiser_scale = quantiser_scale_from_code(wanted_code, c_.nonlinear);
      const QuantiserSetup setup = make_setup(quantiser_scale);
      const bool intra = choice.mode == MacroblockMode::intra;
      const bool edge = mb_x == 0 || mb_x == c_.macroblocks_x - 1;
      if (mb_x == 0) {
        out.put_start_code(static_cast<std::uint8_t>(mb_y + 1));
        out.put(static_cast<std::uint32_t>(wanted_code), 5);
        out.put(0, 1);  // extra_bit_slice
        current_code = wanted_code;
      }

      // Residual coding.
      int pattern = 0;
      const float lambda = rd_lambda(type_, quantiser_scale);
      float residual_saved = 0;
      int residual_bits = 0;
      if (intra) {
        pattern = 63;
        for (int block = 0; block < 6; ++block) {
          if (block < 4) {
            const int bx = mb_x * 2 + (block & 1), by = mb_y * 2 + (block >> 1);
            if (source_dct_ != nullptr) {
              const std::size_t offset = (static_cast<std::size_t>(by) * (c_.macroblocks_x * 2) + bx) * 64;
              std::memcpy(coefficients, source_dct_->original.data() + offset, sizeof coefficients);
            } else {
              forward_dct(source_.y.at(bx * 8, by * 8), source_.y.width, coefficients);
            }
          } else {
            const Plane& plane = block == 4 ? source_.cb : source_.cr;
            forward_dct(plane.at(mb_x * 8, mb_y * 8), plane.width, coefficients);
          }
          quantise_intra(coefficients, *c_.intra_matrix, (*c_.intra_steps)[quantiser_scale], setup, levels[block]);
          // Intra levels are not trimmed: at the I-pictures' small lambda, with the intra
          // quantiser's rounding below the midpoint, trimming them changed the BD-rate by
          // 0.1 % at most on the rendered sequences, not worth the time.
          if (minimal_) std::fill(levels[block] + 1, levels[block] + 64, 0);
        }
      } else {
        predict_macroblock(choice, mb_x, mb_y, prediction);
        if (!minimal_) {
          // The tests on the sum of absolute residuals come first: most blocks of a
          // well-predicted macroblock stop there, before their residual is formed.
          int activities[6];
          block_activities(mb_x, mb_y, prediction, activities);
          for (int block = 0; block < 6; ++block) {
            const int activity = activities[block];
            // |F(u,v)| <= sum|r| / 4 for the orthonormal basis: below the smallest step
            // every level is zero, so the transform can be skipped exactly.
            const QuantiserSteps& steps = (*c_.non_intra_steps)[quantiser_scale];
            if (activity * 0.25f < steps.smallest_step * (1.0f - setup.non_intra_rounding)) continue;
            // Nor is a block of small residual worth its transform: below 10 qscale (sum of
            // absolute residuals) it is left to the prediction, as FFmpeg's mpeg2video does.
            // (15 qscale measured 3-8 % faster on the rendered sequences, BD-rate within
            // 0.4 %, but starved CBR at low qscale: BitrateScheduleIsFollowed.)
            if (activity < kTransformSkipActivity * quantiser_scale) continue;
            const std::uint8_t* original;
            int stride;
            const std::uint8_t* predicted;
            int predicted_stride;
            block_pointers(block, mb_x, mb_y, prediction, original, stride, predicted, predicted_stride);
            residual_8x8(original, stride, predicted, predicted_stride, residual);
            // A coded block costs at least 4 bits (one coefficient, end_of_block) and can save
            // no more than its energy (Parseval): below 4 lambda it would be dropped anyway.
            if (static_cast<float>(residual_energy(residual)) < 4.0f * lambda) continue;
            forward_dct(residual, coefficients);
            if (!quantise_non_intra(coefficients, *c_.non_intra_matrix, steps, setup, levels[block])) continue;
            const BlockCost cost = trim_levels(coefficients, levels[block], *c_.non_intra_matrix, quantiser_scale, lambda);
            // A block not worth its bits is left to the prediction.
            if (cost.distortion_saved < lambda * static_cast<float>(cost.bits)) continue;
            pattern |= 1 << (5 - block);
            residual_saved += cost.distortion_saved;
            residual_bits += cost.bits;
          }
        }
      }

      // Skipped macroblocks (§7.6.6): P: zero vector; B: the previous macroblock's prediction.
      bool may_skip = false;
      if (!intra && !edge) {
        if (type_ == 'P') may_skip = choice.forward == MotionVector{};
        if (type_ == 'B' && have_previous && previous.mode != MacroblockMode::intra) {
          may_skip = previous.mode == choice.mode && (!uses_forward(choice.mode) || previous.forward == choice.forward) &&
                     (!uses_backward(choice.mode) || previous.backward == choice.backward);
        }
      }
      // A residual that could be dropped to skip the macroblock must also pay for the
      // macroblock's header (address increment, type, coded_block_pattern).
      if (may_skip && pattern != 0 && residual_saved < lambda * static_cast<float>(residual_bits + kCodedHeaderBits))
        pattern = 0;
      const bool skip = may_skip && pattern == 0;

      reconstruct(choice, mb_x, mb_y, prediction, levels, pattern, setup, reconstructed);
      count(choice, skip, slice.counts);

      if (skip) {
        dc_predictor[0] = dc_predictor[1] = dc_predictor[2] = dc_reset;
        if (type_ == 'P') predictor[0] = predictor[1] = MotionVector{};
        continue;
      }

      const std::int64_t macroblock_begin = out.bits_written();
      // macroblock_address_increment (with escapes past 33).
      int increment = mb_x - previous_coded_x;
      while (increment > 33) {
        put(out, kMacroblockEscape);
        increment -= 33;
      }
      put(out, macroblock_address_increment_code(increment));
      previous_coded_x = mb_x;

      MacroblockTypeFlags flags;
      flags.intra = intra;
      flags.pattern = !intra && pattern != 0;
      flags.quant = (intra || pattern != 0) && wanted_code != current_code;
      if (type_ == 'P' && !intra) {
        // A zero vector with coded residual is the cheaper "No MC" type.
        flags.motion_forward = !(choice.forward == MotionVector{} && pattern != 0);
      } else if (type_ == 'B' && !intra) {
        flags.motion_forward = uses_forward(choice.mode);
        flags.motion_backward = uses_backward(choice.mode);
      }
      put(out, macroblock_type_code(type_, flags));
      if (flags.quant) {
        out.put(static_cast<std::uint32_t>(wanted_code), 5);
        current_code = wanted_code;
      }
      if (flags.motion_forward) put_vector(out, choice.forward, predictor[0], forward_f_code_);
      if (flags.motion_backward) put_vector(out, choice.backward, predictor[1], backward_f_code_);
      if (flags.pattern) put(out, coded_block_pattern_code(pattern));

      if (intra) {
        const CoefficientTable table = intra_table;
        for (int block = 0; block < 6; ++block) {
          const int component = block < 4 ? 0 : block - 3;
          put_intra_dc(out, levels[block][0] - dc_predictor[component], block < 4);
          dc_predictor[component] = levels[block][0];
          put_coefficients(out, levels[block], 1, table, false);
        }
        predictor[0] = predictor[1] = MotionVector{};
      } else {
        for (int block = 0; block < 6; ++block)
          if (pattern & (1 << (5 - block))) put_coefficients(out, levels[block], 0, CoefficientTable::zero, true);
        dc_predictor[0] = dc_predictor[1] = dc_predictor[2] = dc_reset;
        if (type_ == 'P' && !flags.motion_forward) predictor[0] = MotionVector{};
      }
      if (c_.mpeg1 && mb_x == c_.macroblocks_x - 1) keep_last_macroblock_visible(out, macroblock_begin);
      if (intra || pattern != 0) {
        slice.qscale_sum += quantiser_scale;
        ++slice.qscale_count;
      }
      previous = choice;
      have_previous = true;
    }
  }

  // A slice's last macroblock that starts inside a byte and ends in it (a predicted one with no
  // residual takes 6 or 7 bits) is followed by nothing but the zero bits that align the next
  // start code. JSMpeg, the decoder browsers get from r2m serve, tests for the end of a slice at
  // the next whole byte: there it finds the start code and drops that macroblock, leaving
  // whatever its buffer held (wrong until the next I-picture). MPEG-1's macroblock stuffing
  // before it (11 bits, which every decoder skips) makes the macroblock reach the next byte.
  void keep_last_macroblock_visible(BitWriter& out, std::int64_t begin) {
    const int offset = static_cast<int>(begin & 7);
    const int length = static_cast<int>(out.bits_written() - begin);
    if (offset == 0 || offset + length > 8) return;
    const std::uint32_t macroblock = out.take_last_bits(length);
    put(out, kMacroblockStuffing);
    out.put(macroblock, length);
  }

  QuantiserSetup make_setup(int quantiser_scale) const {
    QuantiserSetup setup;
    setup.standard = c_.mpeg1 ? VideoStandard::mpeg1 : VideoStandard::mpeg2;
    setup.quantiser_scale = quantiser_scale;
    setup.intra_dc_precision_bits = c_.settings->intra_dc_precision_bits;
    return setup;
  }

  // Sum of |original - prediction| of each of the macroblock's six blocks (residual_8x8's
  // return value, without forming the residual): psadbw over a 16-sample luma row yields the
  // left and the right block's row sums at once.
  void block_activities(int mb_x, int mb_y, const std::uint8_t* prediction, int (&activities)[6]) const {
    const std::uint8_t* luma = source_.y.at(mb_x * 16, mb_y * 16);
    const int stride = source_.y.width;
    for (int half = 0; half < 2; ++half) {
      __m128i sums = _mm_setzero_si128();
      for (int y = 8 * half; y < 8 * half + 8; ++y)
        sums = _mm_add_epi64(sums, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(luma + y * stride)),
                                                _mm_load_si128(reinterpret_cast<const __m128i*>(prediction + y * 16))));
      activities[2 * half] = _mm_cvtsi128_si32(sums);
      activities[2 * half + 1] = _mm_extract_epi16(sums, 4);
    }
    for (int component = 0; component < 2; ++component) {
      const Plane& plane = component == 0 ? source_.cb : source_.cr;
      const std::uint8_t* chroma = plane.at(mb_x * 8, mb_y * 8);
      const std::uint8_t* predicted = prediction + 256 + 64 * component;
      __m128i sums = _mm_setzero_si128();
      for (int y = 0; y < 8; y += 2) {
        // Two 8-sample rows per register.
        const __m128i original =
            _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(chroma + y * plane.width)),
                               _mm_loadl_epi64(reinterpret_cast<const __m128i*>(chroma + (y + 1) * plane.width)));
        sums = _mm_add_epi64(sums, _mm_sad_epu8(original, _mm_load_si128(reinterpret_cast<const __m128i*>(predicted + y * 8))));
      }
      activities[4 + component] = _mm_cvtsi128_si32(sums) + _mm_extract_epi16(sums, 4);
    }
  }

  void block_pointers(int block, int mb_x, int mb_y, std::uint8_t* prediction, const std::uint8_t*& original,
                      int& stride, const std::uint8_t*& predicted, int& predicted_stride) const {
    if (block < 4) {
      const int ox = (block & 1) * 8, oy = (block >> 1) * 8;
      original = source_.y.at(mb_x * 16 + ox, mb_y * 16 + oy);
      stride = source_.y.width;
      predicted = prediction + oy * 16 + ox;
      predicted_stride = 16;
    } else {
      const Plane& plane = block == 4 ? source_.cb : source_.cr;
      original = plane.at(mb_x * 8, mb_y * 8);
      stride = plane.width;
      predicted = prediction + (block == 4 ? 256 : 320);
      predicted_stride = 8;
    }
  }

  void reconstruct(const MacroblockChoice& choice, int mb_x, int mb_y, const std::uint8_t* prediction,
                   std::int16_t (&levels)[6][64], int pattern, const QuantiserSetup& setup, std::int16_t* work) {
    Frame& out = *reconstruction_;
    for (int block = 0; block < 6; ++block) {
      std::uint8_t* target;
      int stride;
      const std::uint8_t* predicted;
      int predicted_stride;
      if (block < 4) {
        const int ox = (block & 1) * 8, oy = (block >> 1) * 8;
        target = out.y.at(mb_x * 16 + ox, mb_y * 16 + oy);
        stride = out.y.width;
        predicted = prediction + oy * 16 + ox;
        predicted_stride = 16;
      } else {
        const Plane& plane = block == 4 ? out.cb : out.cr;
        target = plane.at(mb_x * 8, mb_y * 8);
        stride = plane.width;
        predicted = prediction + (block == 4 ? 256 : 320);
        predicted_stride = 8;
      }
      if (choice.mode == MacroblockMode::intra) {
        dequantise_intra(levels[block], *c_.intra_matrix, setup, work);
        inverse_dct_put(work, target, stride);
        continue;
      }
      for (int y = 0; y < 8; ++y) std::memcpy(target + y * stride, predicted + y * predicted_stride, 8);
      if (pattern & (1 << (5 - block))) {
        dequantise_non_intra(levels[block], *c_.non_intra_matrix, setup, work);
        inverse_dct_add(work, target, stride);
      }
    }
  }

  static void count(const MacroblockChoice& choice, bool skip, EncoderStatistics& counts) {
    if (skip) ++counts.skipped_macroblocks;
    switch (choice.mode) {
      case MacroblockMode::intra: ++counts.intra_macroblocks; break;
      case MacroblockMode::forward: ++counts.forward_macroblocks; break;
      case MacroblockMode::backward: ++counts.backward_macroblocks; break;
      case MacroblockMode::bidirectional: ++counts.bidirectional_macroblocks; break;
    }
  }

  const Context& c_;
  const CoefficientCodes& coefficient_codes_ = coefficient_codes();
  const CoefficientBits& coefficient_bits_ = coefficient_bit_counts();
  const std::array<int, 2> end_of_block_bits_{static_cast<int>(end_of_block_code(CoefficientTable::zero).length),
                                              static_cast<int>(end_of_block_code(CoefficientTable::one).length)};
  char type_;
  const Frame& source_;
  const LumaDct* source_dct_;  // null: transform intra luma here
  const Frame* forward_reference_;
  const Frame* backward_reference_;
  const camera::SampledMotionField* forward_field_;
  const camera::SampledMotionField* backward_field_;
  const std::vector<int>& macroblock_qscale_;
  bool minimal_;  // no residual, DC only for intra
  bool repeat_;   // the zero vector toward the reference everywhere
  std::shared_ptr<Frame> reconstruction_;
  std::vector<MacroblockChoice> choices_;
  MotionVector predictor_[2];  // during decide(): the coder's vector predictors, as they will be
  std::array<int, 2> forward_f_code_{1, 1};
  std::array<int, 2> backward_f_code_{1, 1};
  double qscale_sum_ = 0;
  int qscale_count_ = 0;
  EncoderStatistics counts_;
};

}  // namespace

MpegEncoder::Impl::PictureResult MpegEncoder::Impl::code_picture_at(const PictureJob& job, int quantiser_scale,
                                                                   int vbv_delay, CodingEffort effort) {
  // Per-macroblock quantiser_scale: the map (rescaled under CBR) or the picture's value.
  const std::vector<int> macroblock_qscale = macroblock_scales(job.frame->quantiser_map.get(), quantiser_scale);

  PictureCoder::Context context{&settings,       mpeg1,          nonlinear,
                                macroblocks_x,   macroblocks_y,  &intra_matrix,
                                &non_intra_matrix, &intra_steps, &non_intra_steps,
                                level->max_horizontal_f_code, level->max_vertical_f_code};
  PictureCoder coder(context, job.type, *job.frame->padded, job.frame->luma_dct.get(), job.forward_reference,
                     job.backward_reference, job.forward_field, job.backward_field, macroblock_qscale, effort,
                     allocate_frame(frame_pool, coded_width, coded_height));
  coder.decide();

  BitWriter out;
  if (job.starts_gop) {
    write_sequence_header(out);
    write_gop_header(out, job.gop_first_display, settings.closed_gop || coded_count == 0);
  }
  const int picture_type_code = job.type == 'I' ? 1 : job.type == 'P' ? 2 : 3;
  out.put_start_code(kPictureStartCode);
  out.put(static_cast<std::uint32_t>((job.frame->display - job.gop_first_display) & 0x3FF), 10);
  out.put(picture_type_code, 3);
  out.put(static_cast<std::uint32_t>(vbv_delay), 16);
  if (job.type == 'P' || job.type == 'B') {
    out.put(0, 1);  // full_pel_forward_vector
    out.put(mpeg1 ? coder.forward_f_code()[0] : 7, 3);
  }
  if (job.type == 'B') {
    out.put(0, 1);  // full_pel_backward_vector
    out.put(mpeg1 ? coder.backward_f_code()[0] : 7, 3);
  }
  out.put(0, 1);  // extra_bit_picture
  if (!mpeg1) {
    const bool forward = job.type != 'I' && job.forward_reference != nullptr;
    const bool backward = job.type == 'B';
    out.put_start_code(kExtensionStartCode);
    out.put(8, 4);  // picture coding extension
    out.put(forward ? coder.forward_f_code()[0] : 15, 4);
    out.put(forward ? coder.forward_f_code()[1] : 15, 4);
    out.put(backward ? coder.backward_f_code()[0] : 15, 4);
    out.put(backward ? coder.backward_f_code()[1] : 15, 4);
    out.put(static_cast<std::uint32_t>(settings.intra_dc_precision_bits - 8), 2);
    out.put(3, 2);  // picture_structure: frame
    out.put(0, 1);  // top_field_first
    out.put(1, 1);  // frame_pred_frame_dct
    out.put(0, 1);  // concealment_motion_vectors
    out.put(nonlinear ? 1 : 0, 1);
    out.put(settings.intra_vlc_format ? 1 : 0, 1);
    out.put(0, 1);  // alternate_scan
    out.put(0, 1);  // repeat_first_field
    out.put(1, 1);  // chroma_420_type (= progressive_frame)
    out.put(1, 1);  // progressive_frame
    out.put(0, 1);  // composite_display_flag
  }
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
  info.bit_rate = impl_->cbr() ? peak_bit_rate(impl_->settings) : 0;
  info.max_b_frames = impl_->settings.anchor_distance - 1;
  return info;
}

const EncoderSettings& MpegEncoder::settings() const { return impl_->settings; }
const EncoderStatistics& MpegEncoder::statistics() const { return impl_->statistics; }
std::string MpegEncoder::level_name() const { return impl_->level->name; }

}  // namespace r2m::codec

#include "nodes/sink/muxer.h"

#include <algorithm>
#include <cctype>
#include <cstring>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "nodes/codec/ffmpeg/av_error.h"

extern "C" {
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/mem.h>
}

namespace r2m::sink {
namespace {

using codec::av_error_text;

std::string lower_extension(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string extension = path.substr(dot + 1);
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

// The sequence header and its extensions at the start of the first access unit, up to the
// GOP or picture start code: what MP4 and Matroska carry as codec configuration.
std::vector<std::uint8_t> sequence_header_of(const std::vector<std::uint8_t>& access_unit) {
  const std::size_t size = access_unit.size();
  if (size < 4 || access_unit[0] != 0 || access_unit[1] != 0 || access_unit[2] != 1 || access_unit[3] != 0xB3)
    return {};
  for (std::size_t i = 4; i + 3 < size; ++i) {
    if (access_unit[i] == 0 && access_unit[i + 1] == 0 && access_unit[i + 2] == 1 &&
        (access_unit[i + 3] == 0xB8 || access_unit[i + 3] == 0x00))
      return {access_unit.begin(), access_unit.begin() + static_cast<std::ptrdiff_t>(i)};
  }
  return {};
}

// The custom AVIOContext's write callback: hands the bytes to MuxerSettings::output. No
// exception may cross libavformat's C frames, so a failing consumer becomes an I/O error.
int write_to_output(void* opaque, std::uint8_t* data, int size) {
  try {
    (*static_cast<const std::function<void(const std::uint8_t*, std::size_t)>*>(opaque))(data, static_cast<std::size_t>(size));
  } catch (...) {
    return AVERROR_EXTERNAL;
  }
  return size;
}

// Closes what the muxer writes into: the file libavformat opened, or our custom AVIOContext.
int close_output(AVFormatContext* format) {
  if (format->pb == nullptr || (format->oformat->flags & AVFMT_NOFILE)) return 0;
  if (format->flags & AVFMT_FLAG_CUSTOM_IO) {
    av_freep(&format->pb->buffer);
    avio_context_free(&format->pb);
    return 0;
  }
  return avio_closep(&format->pb);
}

}  // namespace

std::string muxer_format_for(const MuxerSettings& settings, codec::VideoStandard standard) {
  if (!settings.format.empty()) {
    if (av_guess_format(settings.format.c_str(), nullptr, nullptr) == nullptr)
      throw MuxError(fmt::format("cannot mux '{}': libavformat has no muxer named '{}'", settings.path, settings.format));
    return settings.format;
  }
  const bool mpeg2 = standard == codec::VideoStandard::mpeg2;
  const std::string extension = lower_extension(settings.path);
  if (extension == "m2v" || extension == "m1v" || extension == "mpv" || extension == "es")
    return mpeg2 ? "mpeg2video" : "mpeg1video";
  // "vob" is libavformat's MPEG-2 program stream (MPEG-2 pack headers); "mpeg" writes MPEG-1
  // system packs, the natural carrier of MPEG-1 video.
  if (extension == "mpg" || extension == "mpeg") return mpeg2 ? "vob" : "mpeg";
  if (extension == "ts" || extension == "m2ts") return "mpegts";
  if (extension == "mp4") return "mp4";
  if (extension == "mkv") return "matroska";
  throw MuxError(fmt::format("cannot choose a container for '{}': use .m2v, .m1v, .mpg, .ts, .mp4 or .mkv, or name the format",
                             settings.path));
}

struct Muxer::Context {
  AVFormatContext* format = nullptr;
  AVStream* stream = nullptr;
  AVPacket* packet = nullptr;
  ~Context() {
    av_packet_free(&packet);
    if (format != nullptr) {
      close_output(format);
      avformat_free_context(format);
    }
  }
};

Muxer::Muxer(const MuxerSettings& settings, const codec::StreamInfo& info)
    : settings_(settings), info_(info), format_(muxer_format_for(settings, info.standard)),
      context_(std::make_unique<Context>()) {
  if (info_.width <= 0 || info_.height <= 0 || info_.fps_numerator <= 0 || info_.fps_denominator <= 0)
    throw MuxError(fmt::format("cannot mux '{}': the stream has no size or frame rate ({}x{} at {}/{} fps)", settings_.path,
                               info_.width, info_.height, info_.fps_numerator, info_.fps_denominator));
  const int allocated =
      avformat_alloc_output_context2(&context_->format, nullptr, format_.c_str(), settings_.path.c_str());
  if (allocated < 0 || context_->format == nullptr)
    throw MuxError(fmt::format("cannot mux '{}' as '{}': {}", settings_.path, format_, av_error_text(allocated)));
  AVFormatContext* format = context_->format;
  // Bit-exact: no library version strings, creation times or random UIDs, so reruns give the
  // same file. Flushing every packet keeps the file on disk as complete as the run.
  format->flags |= AVFMT_FLAG_BITEXACT | AVFMT_FLAG_FLUSH_PACKETS;
  // The transport stream's decoder buffering: the 0.7 s that ffmpeg's command line uses for
  // files, none for live streaming. (The library default, -1, would give PCR = DTS, leaving a
  // player no time to fill its buffer.)
  if (format_ == "mpegts") format->max_delay = settings_.low_latency ? 0 : 700'000;

  AVStream* stream = context_->stream = avformat_new_stream(format, nullptr);
  context_->packet = av_packet_alloc();
  if (stream == nullptr || context_->packet == nullptr) throw MuxError("out of memory setting up the muxer for " + settings_.path);
  AVCodecParameters* parameters = stream->codecpar;
  parameters->codec_type = AVMEDIA_TYPE_VIDEO;
  parameters->codec_id =
      info_.standard == codec::VideoStandard::mpeg2 ? AV_CODEC_ID_MPEG2VIDEO : AV_CODEC_ID_MPEG1VIDEO;
  parameters->width = info_.width;
  parameters->height = info_.height;
  parameters->format = AV_PIX_FMT_YUV420P;
  parameters->bit_rate = info_.bit_rate;
  parameters->field_order = AV_FIELD_PROGRESSIVE;
  parameters->color_range = AVCOL_RANGE_MPEG;
  parameters->video_delay = info_.max_b_frames > 0 ? 1 : 0;
  stream->time_base = AVRational{info_.fps_denominator, info_.fps_numerator};
  stream->avg_frame_rate = AVRational{info_.fps_numerator, info_.fps_denominator};
  stream->r_frame_rate = stream->avg_frame_rate;
  // The program stream muxer sizes its P-STD buffer from the video buffer; give it the
  // MPEG-2 Main Level VBV size (1835008 bits), which no Main Level stream exceeds.
  size_t properties_size = 0;
  AVCPBProperties* properties = av_cpb_properties_alloc(&properties_size);
  if (properties == nullptr) throw MuxError("out of memory setting up the muxer for " + settings_.path);
  properties->buffer_size = 1'835'008;
  properties->max_bitrate = info_.bit_rate;
  properties->avg_bitrate = info_.bit_rate;
  if (av_stream_add_side_data(stream, AV_PKT_DATA_CPB_PROPERTIES, reinterpret_cast<std::uint8_t*>(properties),
                              properties_size) < 0) {
    av_free(properties);
    throw MuxError("out of memory setting up the muxer for " + settings_.path);
  }

  if (format->oformat->flags & AVFMT_NOFILE) return;
  if (settings_.output) {
    // Large enough for most pictures in one call; a larger one arrives in several.
    constexpr int kBufferBytes = 64 * 1024;
    auto* buffer = static_cast<unsigned char*>(av_malloc(kBufferBytes));
    if (buffer != nullptr)
      format->pb = avio_alloc_context(buffer, kBufferBytes, 1, &settings_.output, nullptr, &write_to_output, nullptr);
    if (format->pb == nullptr) {
      av_free(buffer);
      throw MuxError("out of memory setting up the muxer for " + settings_.path);
    }
    format->flags |= AVFMT_FLAG_CUSTOM_IO;
  } else {
    const int opened = avio_open(&format->pb, settings_.path.c_str(), AVIO_FLAG_WRITE);
    if (opened < 0)
      throw MuxError(fmt::format("cannot open '{}' for writing: {}", settings_.path, av_error_text(opened)));
  }
}

Muxer::~Muxer() {
  try {
    close();
  } catch (const std::exception& error) {
    spdlog::error("{}", error.what());
  }
}

void Muxer::write_header(const codec::CodedPicture& first_picture) {
  AVFormatContext* format = context_->format;
  const std::vector<std::uint8_t> sequence_header = sequence_header_of(first_picture.bytes);
  AVCodecParameters* parameters = context_->stream->codecpar;
  if (!sequence_header.empty() && parameters->extradata == nullptr) {
    parameters->extradata = static_cast<std::uint8_t*>(av_mallocz(sequence_header.size() + AV_INPUT_BUFFER_PADDING_SIZE));
    if (parameters->extradata == nullptr) throw MuxError("out of memory muxing " + settings_.path);
    std::memcpy(parameters->extradata, sequence_header.data(), sequence_header.size());
    parameters->extradata_size = static_cast<int>(sequence_header.size());
  }

  AVDictionary* options = nullptr;
  if (format_ == "mpegts" && settings_.low_latency) {
    const int frame_milliseconds = std::max(1, 1000 * info_.fps_denominator / info_.fps_numerator);
    av_dict_set_int(&options, "pcr_period", frame_milliseconds, 0);
  }
  if (format_ == "mp4" && settings_.fragmented_mp4)
    av_dict_set(&options, "movflags", "+frag_keyframe+empty_moov+default_base_moof", 0);
  for (const auto& [name, value] : settings_.format_options) av_dict_set(&options, name.c_str(), value.c_str(), 0);
  const int written = avformat_write_header(format, &options);
  // libavformat leaves the options it did not apply in the dictionary.
  const AVDictionaryEntry* unused = av_dict_get(options, "", nullptr, AV_DICT_IGNORE_SUFFIX);
  const std::string unknown_option = unused != nullptr ? unused->key : "";
  av_dict_free(&options);
  if (written < 0)
    throw MuxError(fmt::format("cannot write the {} header of '{}': {}", format_, settings_.path, av_error_text(written)));
  header_written_ = true;
  if (!unknown_option.empty())
    throw MuxError(fmt::format("cannot mux '{}': the {} muxer has no option '{}'", settings_.path, format_, unknown_option));
}

void Muxer::write(const codec::CodedPicture& picture) {
  if (closed_) throw MuxError(fmt::format("'{}' is already closed", settings_.path));
  if (!header_written_) write_header(picture);

  AVPacket* packet = context_->packet;
  const int allocated = av_new_packet(packet, static_cast<int>(picture.bytes.size()));
  if (allocated < 0) throw MuxError(fmt::format("cannot allocate a packet for '{}': {}", settings_.path, av_error_text(allocated)));
  std::memcpy(packet->data, picture.bytes.data(), picture.bytes.size());
  const AVRational frame_time_base{info_.fps_denominator, info_.fps_numerator};
  packet->pts = av_rescale_q(picture.pts, frame_time_base, context_->stream->time_base);
  packet->dts = av_rescale_q(picture.dts, frame_time_base, context_->stream->time_base);
  packet->duration = av_rescale_q(1, frame_time_base, context_->stream->time_base);
  packet->stream_index = context_->stream->index;
  if (picture.picture_type == 'I') packet->flags |= AV_PKT_FLAG_KEY;

  const int written = av_write_frame(context_->format, packet);
  av_packet_unref(packet);
  if (written < 0)
    throw MuxError(fmt::format("writing picture {} (display {}) to '{}' failed: {}", pictures_written_,
                               picture.display_index, settings_.path, av_error_text(written)));
  ++pictures_written_;
}

void Muxer::write(const codec::CodedPictures& pictures) {
  for (const codec::CodedPicture& picture : pictures.pictures) write(picture);
}

void Muxer::close() {
  if (closed_) return;
  closed_ = true;
  // Release libavformat's state whatever happens below; the error, if any, is rethrown.
  std::unique_ptr<Context> context = std::move(context_);
  AVFormatContext* format = context->format;
  int result = 0;
  std::string stage;
  if (!header_written_) {
    AVDictionary* options = nullptr;
    result = avformat_write_header(format, &options);
    av_dict_free(&options);
    stage = "header";
  }
  if (result >= 0) {
    result = av_write_trailer(format);
    stage = "trailer";
  }
  if (result >= 0 && format->pb != nullptr && !(format->oformat->flags & AVFMT_NOFILE)) {
    avio_flush(format->pb);
    if (format->pb->error < 0) result = format->pb->error;
    const int closed = close_output(format);
    if (result >= 0 && closed < 0) result = closed;
    stage = "file";
  }
  if (result < 0)
    throw MuxError(fmt::format("closing '{}' failed writing the {}: {}", settings_.path, stage, av_error_text(result)));
}

}  // namespace r2m::sink

#pragma once
// libavformat muxing of coded MPEG pictures into a file (or, for live delivery, into memory):
// .m2v/.m1v (elementary stream), .mpg/.mpeg (program stream), .ts, .mp4, .mkv. Packets are
// written and flushed as they arrive, so that a run stopped early leaves a file that decodes
// up to its last complete picture wherever the container allows it (elementary stream, TS,
// PS, Matroska, and fragmented MP4, the MP4 default here).
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "nodes/codec/coded_picture.h"

namespace r2m::sink {

struct MuxerSettings {
  std::string path;
  // libavformat muxer name ("mpeg2video", "vob", "mpeg", "mpegts", "mp4", "matroska", ...);
  // empty: chosen from the path's extension and the stream's standard.
  std::string format;
  // MPEG-TS for live streaming: no mux delay or preload, a PCR with every picture.
  bool low_latency = false;
  // MP4 as moof fragments, one per GOP, instead of a single moov written at close.
  bool fragmented_mp4 = true;
  // When set, the muxed bytes go to this function (through a custom AVIOContext, each
  // picture's as soon as it is written) instead of into the file `path`, which then only
  // names the stream in messages.
  std::function<void(const std::uint8_t* data, std::size_t size)> output;
  // libavformat options (the format's AVOptions, e.g. "pat_period", or the context's, e.g.
  // "max_delay"), applied after those the settings above imply; one it does not know is a
  // MuxError.
  std::vector<std::pair<std::string, std::string>> format_options;
};

// An I/O or libavformat failure; the message names the path and libavformat's reason.
class MuxError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The muxer name the settings resolve to (throws MuxError for an unknown extension).
std::string muxer_format_for(const MuxerSettings& settings, codec::VideoStandard standard);

class Muxer {
 public:
  // Opens (creates or truncates) the file; throws MuxError if it cannot be written.
  Muxer(const MuxerSettings& settings, const codec::StreamInfo& info);
  ~Muxer();  // closes, logging (not throwing) any failure
  Muxer(const Muxer&) = delete;
  Muxer& operator=(const Muxer&) = delete;

  // Pictures in coded order with pts/dts in frames, as the encoders emit them.
  void write(const codec::CodedPicture& picture);
  void write(const codec::CodedPictures& pictures);
  // Writes the trailer and closes the file; later calls do nothing.
  void close();

  const std::string& path() const { return settings_.path; }
  const std::string& format() const { return format_; }
  std::int64_t pictures_written() const { return pictures_written_; }

 private:
  struct Context;
  void write_header(const codec::CodedPicture& first_picture);

  MuxerSettings settings_;
  codec::StreamInfo info_;
  std::string format_;
  std::unique_ptr<Context> context_;
  bool header_written_ = false;
  bool closed_ = false;
  std::int64_t pictures_written_ = 0;
};

}  // namespace r2m::sink

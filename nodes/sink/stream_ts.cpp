#include "nodes/sink/stream_ts.h"

#include <string>

#include "nodes/sink/muxer.h"

namespace r2m::sink {

TransportStreamWriter::TransportStreamWriter(const codec::StreamInfo& info) {
  MuxerSettings settings{.path = "the live MPEG-TS stream", .format = "mpegts", .low_latency = true};
  settings.output = [this](const std::uint8_t* data, std::size_t size) {
    if (out_ != nullptr) out_->insert(out_->end(), data, data + size);
  };
  // A day between PAT/PMT (and SDT) repeats: only I-pictures, which libavformat always
  // precedes with them, carry the tables.
  settings.format_options = {{"max_delay", "100000"},
                             {"omit_video_pes_length", "0"},
                             {"pat_period", "86400"},
                             {"sdt_period", "86400"},
                             {"mpegts_start_pid", std::to_string(kVideoPid)},
                             {"mpegts_pmt_start_pid", std::to_string(kPmtPid)}};
  muxer_ = std::make_unique<Muxer>(settings, info);
}

TransportStreamWriter::~TransportStreamWriter() = default;

void TransportStreamWriter::write(const codec::CodedPicture& picture, std::vector<std::uint8_t>& out) {
  out_ = &out;
  try {
    muxer_->write(picture);
  } catch (...) {
    out_ = nullptr;
    throw;
  }
  out_ = nullptr;
}

}  // namespace r2m::sink

#pragma once
// MPEG transport stream (ISO/IEC 13818-1) for one video elementary stream, written into memory
// picture by picture for live delivery, by libavformat's mpegts muxer (Muxer with an in-memory
// output): each picture becomes one PES packet in whole 188-byte TS packets, flushed as soon as
// it is muxed, so a client can demux every message on its own.
//
// What a live client needs, and the options that give it:
//  - the PES length is written whenever it fits in 16 bits (omit_video_pes_length off), so a
//    demuxer knows the picture is complete at its last byte instead of waiting for the next
//    picture (JSMpeg's TS demuxer does exactly that; longer pictures end in a packet padded
//    with adaptation-field stuffing, which JSMpeg takes for the end too);
//  - PAT and PMT before every I-picture and nowhere else (pat_period longer than any session):
//    a client joining or resynchronising needs no more than one GOP; the SDT once, at the start;
//  - a PCR in the first packet of every picture (the Muxer's low-latency PCR period), running
//    100 ms ahead of decoding (max_delay), against libavformat's 0.7 s for files;
//  - the video on PID 0x100 and the PMT on 0x1000 (JSMpeg finds the video by its PES stream id
//    0xE0, FFmpeg and other players through the PMT).
#include <cstdint>
#include <memory>
#include <vector>

#include "nodes/codec/coded_picture.h"

namespace r2m::sink {

class Muxer;

class TransportStreamWriter {
 public:
  static constexpr int kPacketSize = 188;
  static constexpr std::uint16_t kPmtPid = 0x1000;
  static constexpr std::uint16_t kVideoPid = 0x100;

  // Throws MuxError when the stream has no size or frame rate.
  explicit TransportStreamWriter(const codec::StreamInfo& info);
  ~TransportStreamWriter();
  TransportStreamWriter(const TransportStreamWriter&) = delete;
  TransportStreamWriter& operator=(const TransportStreamWriter&) = delete;

  // Appends the TS packets of one picture (coded order, pts/dts in frames) to `out`; the first
  // picture's start with the SDT, PAT and PMT.
  void write(const codec::CodedPicture& picture, std::vector<std::uint8_t>& out);

 private:
  std::vector<std::uint8_t>* out_ = nullptr;  // where the muxer's bytes go during write()
  std::unique_ptr<Muxer> muxer_;
};

}  // namespace r2m::sink

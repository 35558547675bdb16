// The streams that tests/serve/jsmpeg_interop.mjs decodes with JSMpeg: our encoder's MPEG-1 in
// the serve pipeline's form (I/P only, closed GOPs, the renderer's exact motion, here the
// codec's synthetic moving sequence), written as our MPEG-TS, as r2m serve sends it. Beside it
// the encoder's own reconstructions and libavcodec's decode of the same stream.
//   serve_stream_fixture OUT_DIR FRAMES GOP QSCALE [WIDTH HEIGHT [CBR_BITRATE]]
// QSCALE codes at a constant qscale; with CBR_BITRATE > 0 the rate control codes at that many
// bits/s instead, from QSCALE (a starved rate makes it repeat pictures and a generous one stuff
// them). Writes OUT_DIR/stream.ts, OUT_DIR/reconstruction.y and OUT_DIR/ffmpeg.y (luma planes
// in display order); prints one line per frame: "frame F type T repeated R ffmpeg_psnr P".
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "nodes/codec/mpeg_encoder.h"
#include "nodes/codec/synthetic_sequence.h"
#include "nodes/sink/stream_ts.h"
#include "nodes/sink/video_decoder.h"

int main(int argc, char** argv) {
  using namespace r2m;
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s OUT_DIR FRAMES GOP QSCALE [WIDTH HEIGHT [CBR_BITRATE]]\n", argv[0]);
    return 2;
  }
  const std::filesystem::path out = argv[1];
  const int frames = std::atoi(argv[2]);
  codec::EncoderSettings settings;
  settings.standard = codec::VideoStandard::mpeg1;
  settings.width = argc > 6 ? std::atoi(argv[5]) : 256;
  settings.height = argc > 6 ? std::atoi(argv[6]) : 256;
  settings.gop_size = std::atoi(argv[3]);
  settings.anchor_distance = 1;
  settings.closed_gop = true;
  settings.qscale = std::atoi(argv[4]);
  if (argc > 7 && std::atoll(argv[7]) > 0) {
    settings.rate_control = codec::RateControlMode::constant_bitrate;
    settings.bit_rate = std::atoll(argv[7]);
    settings.vbv_buffer_bits = settings.bit_rate / 2;
    settings.max_qscale_step = 2;
  }
  codec::testing::SyntheticSequence sequence;
  sequence.width = settings.width;
  sequence.height = settings.height;

  std::filesystem::create_directories(out);
  codec::MpegEncoder encoder(settings);
  sink::TransportStreamWriter writer(encoder.info());
  std::vector<std::uint8_t> transport;
  std::map<int, std::shared_ptr<const image::YuvFrame>> reconstructions;
  std::map<int, const codec::CodedPicture*> pictures;
  std::vector<codec::CodedPicture> coded;
  coded.reserve(static_cast<std::size_t>(frames) + 1);
  auto take = [&](codec::PushResult& result) {
    for (std::size_t i = 0; i < result.pictures.size(); ++i) {
      writer.write(result.pictures[i], transport);
      reconstructions[result.pictures[i].display_index] = result.reconstructions[i];
      coded.push_back(std::move(result.pictures[i]));
      pictures[coded.back().display_index] = &coded.back();
    }
  };
  for (int frame = 0; frame < frames; ++frame) {
    codec::PushResult result = encoder.push(frame, sequence.render(frame), sequence.motion(frame));
    take(result);
  }
  codec::PushResult rest = encoder.flush();
  take(rest);

  std::ofstream(out / "stream.ts", std::ios::binary)
      .write(reinterpret_cast<const char*>(transport.data()), static_cast<std::streamsize>(transport.size()));
  std::ofstream luma(out / "reconstruction.y", std::ios::binary);
  for (const auto& [frame, picture] : reconstructions)
    luma.write(reinterpret_cast<const char*>(picture->y.data()), static_cast<std::streamsize>(picture->y.size()));
  luma.close();

  const sink::DecodedVideo decoded = sink::decode_video((out / "stream.ts").string());
  if (decoded.frames.size() != reconstructions.size()) {
    std::fprintf(stderr, "libavcodec decoded %zu frames of %zu\n", decoded.frames.size(), reconstructions.size());
    return 1;
  }
  std::ofstream ffmpeg(out / "ffmpeg.y", std::ios::binary);
  for (const image::YuvFrame& picture : decoded.frames)
    ffmpeg.write(reinterpret_cast<const char*>(picture.y.data()), static_cast<std::streamsize>(picture.y.size()));
  ffmpeg.close();
  for (const auto& [frame, picture] : reconstructions)
    std::printf("frame %d type %c repeated %d ffmpeg_psnr %.2f\n", frame, pictures[frame]->picture_type,
                pictures[frame]->repeated ? 1 : 0, sink::luma_psnr(*picture, decoded.frames[static_cast<std::size_t>(frame)]));
  return 0;
}

#include "nodes/codec/ffmpeg/av_error.h"

extern "C" {
#include <libavutil/error.h>
}

namespace r2m::codec {

std::string av_error_text(int error_code) {
  char buffer[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(error_code, buffer, sizeof buffer);
  return buffer;
}

}  // namespace r2m::codec

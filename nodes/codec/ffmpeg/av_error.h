#pragma once
// libav* error codes as text, for the messages of everything here that calls FFmpeg (the
// baseline encoder, the muxer, the test decoder).
#include <string>

namespace r2m::codec {

std::string av_error_text(int error_code);

}  // namespace r2m::codec

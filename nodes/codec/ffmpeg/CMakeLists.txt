# The decoupled baseline encoder: libavcodec's mpeg2video / mpeg1video with its own motion search,
# and its node type `ffmpeg_encode`.
add_library(r2m_ffmpeg_codec STATIC av_error.cpp ffmpeg_encoder.cpp ffmpeg_encode.cpp)
target_link_libraries(r2m_ffmpeg_codec PUBLIC r2m_deps r2m_graph PRIVATE PkgConfig::FFMPEG)

# Decoding the streams back uses the sink stage's test utilities (nodes/sink/video_decoder.h).
r2m_test(ffmpeg_encoder_test SOURCES ffmpeg_encoder_test.cpp ffmpeg_encode_test.cpp LIBS r2m_ffmpeg_codec r2m_sink)

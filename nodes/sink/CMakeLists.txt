# Sinks: libavformat muxing and its node type `mux`, plus the decoding utility and test
# pattern other stages' tests judge outputs with.
add_library(r2m_sink STATIC muxer.cpp mux.cpp video_decoder.cpp test_pattern.cpp
  stream_channel.cpp stream_ts.cpp stream_bitrate.cpp stream_sink.cpp)
# The streaming nodes: stream_bitrate feeds mpeg_encode (r2m_codec) a live target.
target_link_libraries(r2m_sink PUBLIC r2m_deps r2m_graph r2m_ffmpeg_codec r2m_codec PRIVATE PkgConfig::FFMPEG)

r2m_test(sink_test SOURCES muxer_test.cpp mux_test.cpp video_decoder_test.cpp LIBS r2m_sink r2m_ffmpeg_codec)

r2m_test(stream_test SOURCES stream_test.cpp LIBS r2m_sink PkgConfig::FFMPEG)

# r2m_codec: render2mpeg's own MPEG-2 / MPEG-1 video encoder, steered by the renderer's motion.
add_library(r2m_codec STATIC
  vlc_tables.cpp
  dct.cpp
  quantiser.cpp
  motion_compensation.cpp
  rate_control.cpp
  encoder_settings.cpp
  padded_frame.cpp
  motion_candidates.cpp
  macroblock_decisions.cpp
  macroblock_vlc.cpp
  rd_quantisation.cpp
  slice_coding.cpp
  mpeg_headers.cpp
  mpeg_encoder.cpp
  mpeg_encode.cpp)
target_link_libraries(r2m_codec PUBLIC r2m_deps r2m_graph)
# mpeg_encode's adaptive quantisation asks the masking model, which the perceptual stage shares.
target_link_libraries(r2m_codec PUBLIC r2m_masking)

r2m_test(r2m_codec_vlc_tables_test SOURCES vlc_tables_test.cpp LIBS r2m_codec)
r2m_test(r2m_codec_bit_writer_test SOURCES bit_writer_test.cpp LIBS r2m_codec)
r2m_test(r2m_codec_dct_test SOURCES dct_test.cpp LIBS r2m_codec)
r2m_test(r2m_codec_quantiser_test SOURCES quantiser_test.cpp LIBS r2m_codec)
r2m_test(r2m_codec_motion_compensation_test SOURCES motion_compensation_test.cpp LIBS r2m_codec)
# Conformance: our streams decoded by libavcodec.
r2m_test(r2m_codec_mpeg_encoder_test SOURCES mpeg_encoder_test.cpp LIBS r2m_codec PkgConfig::FFMPEG)
r2m_test(r2m_codec_mpeg_encode_test SOURCES mpeg_encode_test.cpp LIBS r2m_codec)

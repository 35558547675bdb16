# The coupling of renderer and encoder across nodes: adaptive quantisation through
# encoder and decoder, and whole coupled pipelines through the built r2m at small size.
if(TARGET r2m_sink AND TARGET r2m_codec AND TARGET r2m_perceptual)
  r2m_test(coupling_adaptive_quantisation_test SOURCES adaptive_quantisation_test.cpp
           LIBS r2m_codec r2m_perceptual r2m_sink)
endif()

if(TARGET r2m_sink)
  foreach(name threshold_trend coupled_pipeline)
    r2m_test(coupling_${name}_test SOURCES ${name}_test.cpp LIBS r2m_sink r2m_app r2m_deps LABEL integration)
    target_compile_definitions(coupling_${name}_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
    add_dependencies(coupling_${name}_test r2m)
  endforeach()
endif()

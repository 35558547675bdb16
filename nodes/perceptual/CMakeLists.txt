add_library(r2m_perceptual STATIC
  threshold_maps.cpp
  dct_threshold.cpp
)
target_link_libraries(r2m_perceptual PUBLIC r2m_graph r2m_masking)
# The per-coefficient and per-pixel loops only vectorise when GCC may assume that floating-point
# exceptions are not observed (selects before conversions, rounding); nothing here reads the
# exception flags, and results of finite arithmetic are unchanged.
target_compile_options(r2m_perceptual PRIVATE -fno-trapping-math)

r2m_test(perceptual_threshold_maps_test SOURCES threshold_maps_test.cpp LIBS r2m_perceptual)
r2m_test(perceptual_dct_threshold_test SOURCES dct_threshold_test.cpp LIBS r2m_perceptual)

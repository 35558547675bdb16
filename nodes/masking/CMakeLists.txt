# r2m_masking: the perceptual masking model (ALGORITHMS.md §5, Eq. 1-5) and the adaptive
# quantisation built on it, over the encoder's luma DCT. Graph-free: the codec stage (adaptive
# quantisation in mpeg_encode) and the perceptual stage (dct_threshold) both use it, and
# neither includes the other's code for it.
add_library(r2m_masking STATIC threshold_model.cpp adaptive_quantisation.cpp)
target_link_libraries(r2m_masking PUBLIC r2m_deps)
# The per-coefficient and per-pixel loops only vectorise when GCC may assume that floating-point
# exceptions are not observed (selects before conversions, rounding); nothing here reads the
# exception flags, and results of finite arithmetic are unchanged.
target_compile_options(r2m_masking PRIVATE -fno-trapping-math)

r2m_test(masking_fast_math_test SOURCES fast_math_test.cpp LIBS r2m_masking)
r2m_test(masking_threshold_model_test SOURCES threshold_model_test.cpp LIBS r2m_masking)
r2m_test(masking_adaptive_quantisation_test SOURCES adaptive_quantisation_test.cpp LIBS r2m_masking)

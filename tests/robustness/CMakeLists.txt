# The robustness suite: failure injection through the built r2m, numerical stress
# of whole pipelines (read back through --dump aux) and of the light tree.
r2m_test(robustness_failure_test SOURCES failure_injection_test.cpp LIBS r2m_sink r2m_deps)
target_compile_definitions(robustness_failure_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(robustness_failure_test r2m)

r2m_test(robustness_stress_test SOURCES numerical_stress_test.cpp LIBS r2m_sink r2m_app r2m_deps)
target_compile_definitions(robustness_stress_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(robustness_stress_test r2m)

r2m_test(robustness_light_test SOURCES light_stress_test.cpp LIBS r2m_light_core)

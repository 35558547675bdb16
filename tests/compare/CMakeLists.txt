# `r2m compare` and `r2m bench` end to end (they run the built program), and the README's
# node catalogue against `r2m nodes --markdown`.
r2m_test(compare_test SOURCES compare_test.cpp LIBS r2m_deps LABEL integration)
target_compile_definitions(compare_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(compare_test r2m)

r2m_test(compare_scope_test SOURCES compare_scope_test.cpp LIBS r2m_deps LABEL integration)
target_compile_definitions(compare_scope_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(compare_scope_test r2m)

r2m_test(compare_reference_test SOURCES compare_reference_test.cpp LIBS r2m_deps LABEL integration)
target_compile_definitions(compare_reference_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(compare_reference_test r2m)

r2m_test(readme_catalogue_test SOURCES readme_catalogue_test.cpp LIBS r2m_deps)
target_compile_definitions(readme_catalogue_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(readme_catalogue_test r2m)

# The paper's study at small scale, as CI runs it: every scene whose assets are present.
add_test(NAME bench_paper_quick
         COMMAND r2m bench paper --quick --out ${CMAKE_CURRENT_BINARY_DIR}/bench-paper-quick
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
# 81-86 s on a quiet machine with Walter's stopping rule, 170 s on a machine loaded 4-14 with the
# cut_error rule (larger cuts); the margin is for shared machines, not for the study growing.
# Instrumented, it ran past 900 s (address,undefined at load 13); ./r2m gives sanitizer runs 3600.
if(R2M_SANITIZE)
  set(bench_paper_quick_timeout 3600)
else()
  set(bench_paper_quick_timeout 900)
endif()
set_tests_properties(bench_paper_quick PROPERTIES TIMEOUT ${bench_paper_quick_timeout} LABELS integration)

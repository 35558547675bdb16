# Cross-node tests: they run the built r2m program, so they depend on it.
if(TARGET r2m_sink)
  r2m_test(golden_pipeline_test SOURCES golden_pipeline_test.cpp LIBS r2m_sink r2m_app r2m_deps LABEL integration)
  target_compile_definitions(golden_pipeline_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
  add_dependencies(golden_pipeline_test r2m)
  r2m_test(gltf_pipeline_test SOURCES gltf_pipeline_test.cpp LIBS r2m_app r2m_deps LABEL integration)
  target_compile_definitions(gltf_pipeline_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
  add_dependencies(gltf_pipeline_test r2m)
endif()

r2m_test(registry_test SOURCES registry_test.cpp LIBS r2m_nodes)
target_compile_definitions(registry_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")

r2m_test(invalid_pipelines_test SOURCES invalid_pipelines_test.cpp LIBS r2m_nodes)
target_compile_definitions(invalid_pipelines_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(invalid_pipelines_test r2m)

r2m_test(invalid_scenes_test SOURCES invalid_scenes_test.cpp LIBS r2m_scene)
target_compile_definitions(invalid_scenes_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(invalid_scenes_test r2m)

r2m_test(command_line_test SOURCES command_line_test.cpp LIBS r2m_deps)
target_compile_definitions(command_line_test PRIVATE R2M_BINARY="$<TARGET_FILE:r2m>")
add_dependencies(command_line_test r2m)

# Outputs do not depend on the thread count: output_identity.sh (whose main use is comparing two
# builds, see its head) with this r2m on one worker thread and on two. The static Cornell box
# has cached frames, whose dumps the framework writes as well.
add_test(NAME output_identity_threads
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/output_identity.sh $<TARGET_FILE:r2m> $<TARGET_FILE:r2m>
                 pipelines/cornell-box.yaml pipelines/cornell-box-static.yaml pipelines/cornell-box-ffmpeg.yaml
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(output_identity_threads PROPERTIES
                     ENVIRONMENT "R2M_IDENTITY_THREADS_REF=1;R2M_IDENTITY_THREADS_NEW=2;R2M_IDENTITY_STRICT=1"
                     FAIL_REGULAR_EXPRESSION "FAIL|skip" TIMEOUT 600 LABELS integration)

if(TARGET r2m_sink AND TARGET r2m_light_core)
  add_subdirectory(robustness)
endif()

add_subdirectory(coupling)

add_subdirectory(compare)

add_subdirectory(distributed)

add_subdirectory(layers)

# libFuzzer targets: only in the clang build of `./r2m test --fuzz SECONDS` (build-fuzz/).
if(R2M_FUZZ)
  add_subdirectory(fuzz)
endif()

# The walking figure of scenes/walker.yaml: build/tests/write_walker scenes/walker/walker.gltf
# regenerates the committed file (the scene test checks that it is up to date).
add_executable(write_walker write_walker.cpp)
# As r2m_gltf_test, which compares its output with the committed file: the same bits from gcc and clang.
target_compile_options(write_walker PRIVATE -ffp-contract=off)
target_link_libraries(write_walker PRIVATE r2m_deps)

# libFuzzer targets (robustness). Only in a clang build configured with -DR2M_FUZZ=ON,
# as `./r2m test --fuzz SECONDS` does (build-fuzz/): there every library is compiled with
# -fsanitize=fuzzer-no-link,address,undefined for coverage and checks, and these targets add
# libFuzzer's main. Seeds: the shipped pipelines and scenes plus corpus/obj; dictionaries in
# this folder.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "R2M_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()

function(r2m_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

r2m_fuzzer(pipeline_loader_fuzzer SOURCES pipeline_loader_fuzzer.cpp LIBS r2m_nodes)
r2m_fuzzer(scene_loader_fuzzer SOURCES scene_loader_fuzzer.cpp LIBS r2m_scene)
r2m_fuzzer(obj_loader_fuzzer SOURCES obj_loader_fuzzer.cpp LIBS r2m_scene)

cmake_minimum_required(VERSION 3.25)
project(render2mpeg LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(R2M_NATIVE "Optimise for this machine's CPU (-march=native)" ON)
set(R2M_SANITIZE "" CACHE STRING "Comma-separated sanitizers (address,undefined or thread)")

# -Wno-psabi: 16-lane vectors (light::PixelLanes) cross only inline functions of one
# build, so GCC's note that their calling convention differs without AVX-512 does not apply.
add_compile_options(-Wall -Wextra -Wpedantic -Wno-missing-field-initializers -Wno-psabi)
if(R2M_NATIVE)
  add_compile_options(-march=native)
endif()
if(R2M_SANITIZE)
  add_compile_options(-fsanitize=${R2M_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${R2M_SANITIZE})
endif()

# Every dependency is a Debian 12 package that ./r2m installs; nothing is downloaded at build time.
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(glm REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb REQUIRED)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
# Debian builds stb into libstb (stb_image, stb_image_write, stb_image_resize): link it rather
# than defining STB_*_IMPLEMENTATION in our sources.
find_library(STB_LIBRARY stb REQUIRED)
# Distributed runs (mpirun -np N r2m run ...): built when MPI is found, which ./r2m installs
# (openmpi-bin, libopenmpi-dev); without it r2m is the single-process program.
find_package(MPI COMPONENTS CXX)

add_library(r2m_deps INTERFACE)
target_include_directories(r2m_deps INTERFACE ${CMAKE_SOURCE_DIR} ${STB_INCLUDE_DIR} ${TINYGLTF_INCLUDE_DIR})
target_link_libraries(r2m_deps INTERFACE TBB::tbb glm::glm yaml-cpp fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json ${STB_LIBRARY} Threads::Threads)

enable_testing()
include(GoogleTest)

# r2m_test(NAME SOURCES... LIBS ... [LABEL integration]): a GoogleTest binary registered with
# CTest, test by test. LABEL integration marks binaries that run whole pipelines through the r2m
# program (minutes each under the sanitizers); CI's sanitizer pass leaves them out (-LE integration).
function(r2m_test name)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  # Tests find the repository (pipelines, scenes, tests/ data) through this, or R2M_SOURCE_DIR.
  target_compile_definitions(${name} PRIVATE R2M_SOURCE_DIR_FALLBACK="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "R2M_SOURCE_DIR=${CMAKE_SOURCE_DIR}" LABELS "${ARG_LABEL}")
endfunction()

add_subdirectory(graph)
# Each stage folder owns one library (and its tests); stages are listed in dependency order.
# Every stage is required: nodes/all_nodes.cpp registers the node types of all of them.
# masking is no stage but the graph-free library codec and perceptual share (docs/ARCHITECTURE.md).
set(r2m_stages scene accel camera light shade image masking codec codec/ffmpeg perceptual reproject sink debug)
foreach(stage ${r2m_stages})
  add_subdirectory(nodes/${stage})
endforeach()
add_subdirectory(nodes)
add_subdirectory(app)
if(EXISTS ${CMAKE_SOURCE_DIR}/tests/CMakeLists.txt)
  add_subdirectory(tests)
endif()
# Sanitizer builds leave the benchmarks out: the suite never runs them, and each is one more
# instrumented program to compile on a shared machine.
option(R2M_BENCHMARKS "build the benchmark programs in bench/" ON)
if(R2M_BENCHMARKS AND EXISTS ${CMAKE_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

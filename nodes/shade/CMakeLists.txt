add_library(r2m_shade STATIC
  direct_lighting.cpp
  direct_light.cpp
  indirect_lighting.cpp
  tile_lightcut.cpp
  frontier_memory.cpp
  pixel_reuse.cpp
  irradiance_cache.cpp
  shading_outputs.cpp
  cached_indirect.cpp
  lightcut_constant.cpp
  brute_force.cpp
  path_tracing.cpp
  path_trace.cpp)
target_link_libraries(r2m_shade PUBLIC r2m_graph r2m_accel r2m_camera r2m_light r2m_image r2m_perceptual r2m_reproject)

r2m_test(shade_direct_light_test SOURCES direct_light_test.cpp LIBS r2m_shade)

# Real-scene fixtures (direct-lit anchor VPLs, traced frames) for the tests and benchmarks.
add_library(r2m_shade_fixture STATIC shading_fixture.cpp)
target_link_libraries(r2m_shade_fixture PUBLIC r2m_shade)

r2m_test(shade_indirect_test SOURCES indirect_test.cpp LIBS r2m_shade_fixture)
r2m_test(shade_path_trace_test SOURCES path_trace_test.cpp LIBS r2m_shade_fixture)
r2m_test(shade_compensation_test SOURCES compensation_test.cpp LIBS r2m_shade_fixture)

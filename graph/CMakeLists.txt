add_library(r2m_graph STATIC
  band.cpp descriptor.cpp diagnostics.cpp dumps.cpp executor.cpp harness.cpp node.cpp output_files.cpp parameters.cpp
  pipeline.cpp profiler.cpp registry.cpp roles.cpp)
target_link_libraries(r2m_graph PUBLIC r2m_deps)

r2m_test(graph_test SOURCES graph_test.cpp band_test.cpp distributed_test.cpp LIBS r2m_graph)

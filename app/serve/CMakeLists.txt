# r2m serve: the HTTP/WebSocket streaming server (Boost.Beast, header-only from libboost-dev).
find_package(Boost 1.74 REQUIRED)
# The link estimator and the request guard need nothing of the rest: their tests link them alone.
add_library(r2m_serve_core STATIC link_estimator.cpp request_guard.cpp)
target_link_libraries(r2m_serve_core PUBLIC r2m_deps)
r2m_test(serve_core_test SOURCES link_estimator_test.cpp request_guard_test.cpp LIBS r2m_serve_core)

add_library(r2m_serve STATIC server.cpp session.cpp camera_control.cpp)
target_link_libraries(r2m_serve PUBLIC r2m_nodes r2m_serve_core Boost::boost)
target_compile_definitions(r2m_serve PUBLIC R2M_WEB_ROOT="${CMAKE_SOURCE_DIR}/web")

# The browser and protocol tests live in tests/serve; they run the built r2m.
add_subdirectory(${CMAKE_SOURCE_DIR}/tests/serve ${CMAKE_BINARY_DIR}/tests/serve)

# r2m serve end to end against the built r2m: a real headless browser (Debian chromium through
# playwright-core from web/node_modules) for the page, and Node WebSocket clients for the
# 8-session load. Exit code 77 (skipped) when chromium or web/node_modules is missing.
# Off by default: together they take about three minutes of wall time with both cores fully
# loaded, which the default suite's budget cannot carry; -DR2M_SERVE_BROWSER_TEST=ON runs them.
option(R2M_SERVE_BROWSER_TEST "run the headless-browser and session-load tests of r2m serve" OFF)
find_program(R2M_NODE_EXECUTABLE node)
if(R2M_NODE_EXECUTABLE AND R2M_SERVE_BROWSER_TEST)
  add_test(NAME serve_browser_test
           COMMAND ${R2M_NODE_EXECUTABLE} --experimental-websocket ${CMAKE_CURRENT_SOURCE_DIR}/serve_test.mjs
                   $<TARGET_FILE:r2m> ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-stream.yaml
                   ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-stream-per-pixel.yaml ${CMAKE_SOURCE_DIR}/web
                   ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(serve_browser_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
  add_test(NAME serve_sessions_test
           COMMAND ${R2M_NODE_EXECUTABLE} --experimental-websocket ${CMAKE_CURRENT_SOURCE_DIR}/serve_sessions_test.mjs
                   $<TARGET_FILE:r2m> ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-stream.yaml 30 128x128)
  set_tests_properties(serve_sessions_test PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE)
endif()

# Our MPEG-1 streams in JSMpeg as shipped (no page corrections) against FFmpeg, in Node: no
# browser needed, about 10 s, so in the default suite.
add_executable(serve_stream_fixture stream_fixture.cpp)
target_link_libraries(serve_stream_fixture PRIVATE r2m_codec r2m_sink)
if(R2M_NODE_EXECUTABLE)
  add_test(NAME serve_jsmpeg_interop_test
           COMMAND ${R2M_NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/jsmpeg_interop.mjs
                   $<TARGET_FILE:serve_stream_fixture> ${CMAKE_SOURCE_DIR}/web ${CMAKE_CURRENT_BINARY_DIR}/interop)
  set_tests_properties(serve_jsmpeg_interop_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()

# r2m serve end to end against the built r2m: a real headless browser (Debian chromium through
# playwright-core from web/node_modules) for the page, Node WebSocket clients for the protocol
# and the load, and JSMpeg in Node for the stream's interoperability. Each exits 77 (CTest:
# skipped) when chromium or web/node_modules is missing.
#
# In the default suite, short: serve_quick_test (real Chromium: the page with ?token= loads and
# plays, a key press reaches the screen, a foreign Host and a forged acknowledgement are
# refused, a failing session reaches the page, which reconnects; about 30 s) and
# serve_jsmpeg_interop_test (stock JSMpeg against FFmpeg; about 10 s).
# Labelled `long` (`./r2m test` leaves them out; `./r2m test -L long` runs them):
# serve_throttle_test (CDP network throttling to 200 kbit/s for 60 s and back, about 2 min),
# serve_browser_test (bandwidth coupling on the per-pixel pipeline, about 3 min) and
# serve_sessions_test (eight sessions' memory, about 1 min).
find_program(R2M_NODE_EXECUTABLE node)
add_executable(serve_stream_fixture stream_fixture.cpp)
target_link_libraries(serve_stream_fixture PRIVATE r2m_codec r2m_sink)
if(NOT R2M_NODE_EXECUTABLE)
  return()
endif()
set(serve_node ${R2M_NODE_EXECUTABLE} --experimental-websocket)
set(serve_pipeline ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-stream.yaml)

add_test(NAME serve_quick_test
         COMMAND ${serve_node} ${CMAKE_CURRENT_SOURCE_DIR}/serve_quick_test.mjs $<TARGET_FILE:r2m> ${serve_pipeline}
                 ${CMAKE_CURRENT_SOURCE_DIR}/pipelines/cornell-box-stream-failing.yaml ${CMAKE_SOURCE_DIR}/web
                 ${CMAKE_CURRENT_BINARY_DIR}/quick)
set_tests_properties(serve_quick_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 RUN_SERIAL TRUE)

add_test(NAME serve_jsmpeg_interop_test
         COMMAND ${R2M_NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/jsmpeg_interop.mjs
                 $<TARGET_FILE:serve_stream_fixture> ${CMAKE_SOURCE_DIR}/web ${CMAKE_CURRENT_BINARY_DIR}/interop)
set_tests_properties(serve_jsmpeg_interop_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

add_test(NAME serve_throttle_test
         COMMAND ${serve_node} ${CMAKE_CURRENT_SOURCE_DIR}/serve_throttle_test.mjs $<TARGET_FILE:r2m> ${serve_pipeline}
                 ${CMAKE_SOURCE_DIR}/web ${CMAKE_CURRENT_BINARY_DIR}/throttle)
set_tests_properties(serve_throttle_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE LABELS long)

add_test(NAME serve_browser_test
         COMMAND ${serve_node} ${CMAKE_CURRENT_SOURCE_DIR}/serve_test.mjs $<TARGET_FILE:r2m> ${serve_pipeline}
                 ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-stream-per-pixel.yaml ${CMAKE_SOURCE_DIR}/web
                 ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(serve_browser_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE LABELS long)

add_test(NAME serve_sessions_test
         COMMAND ${serve_node} ${CMAKE_CURRENT_SOURCE_DIR}/serve_sessions_test.mjs $<TARGET_FILE:r2m> ${serve_pipeline} 30 128x128)
set_tests_properties(serve_sessions_test PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE LABELS long)

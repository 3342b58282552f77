# server/console/: the operator console (HTTP + WebSocket on Boost.Beast, page in server/web/).
# console_http is the socket-free part (request checks, logins, REST API, state), small
# enough for the fuzz preset; console adds the network server and the control-channel
# backend, and is linked into swimcap-server.
swimcap_add_library(console_http
  SOURCES console_state.cpp console_api.cpp console_config.cpp
  PUBLIC_LIBS swimcap::common Boost::boost nlohmann_json::nlohmann_json
  PRIVATE_LIBS OpenSSL::Crypto toml11::toml11)
swimcap_add_fuzzer(console_http SOURCES console_http_fuzzer.cpp LIBS swimcap::console_http)
# h-chaos: the console's WebSocket frames and its [console] config, and the server's control
# channel decoder (server/control_channel_fuzz.cpp: server/ itself is not in the fuzz preset;
# control_channel.cpp needs only common, nlohmann_json and OpenSSL).
swimcap_add_fuzzer(console_ws SOURCES console_ws_fuzz.cpp LIBS swimcap::console_http)
swimcap_add_fuzzer(console_config SOURCES console_config_fuzz.cpp LIBS swimcap::console_http)
swimcap_add_fuzzer(control_decoder
  SOURCES ${PROJECT_SOURCE_DIR}/server/control_channel_fuzz.cpp ${PROJECT_SOURCE_DIR}/server/control_channel.cpp
  LIBS swimcap::common nlohmann_json::nlohmann_json OpenSSL::Crypto)

if(SWIMCAP_FUZZ_ONLY)
  return()
endif()

swimcap_add_library(console
  SOURCES console_server.cpp control_backend.cpp
  PUBLIC_LIBS swimcap::console_http
  PRIVATE_LIBS swimcap::server_daemon Threads::Threads)
# Boost.Asio/Beast trip GCC 12's -Wnull-dereference inside Boost's own headers (as in server/).
# Under TSan GCC 12 also warns (-Wtsan) that Asio's atomic_thread_fence is not
# instrumented (as in proto/ and server/).
set(console_asio_opts -Wno-null-dereference)
if(SWIMCAP_SANITIZE MATCHES "thread" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND console_asio_opts -Wno-tsan)
endif()
set_source_files_properties(console_server.cpp console_api.cpp PROPERTIES COMPILE_OPTIONS "${console_asio_opts}")

swimcap_add_test(console/api SOURCES console_api_test.cpp LIBS swimcap::console_http LABELS parser TIMEOUT 60)
# console/state parses the daemon's status and take replies (trusted only by shape) and has a
# poller-vs-readers test: both sanitizer presets rerun it.
swimcap_add_test(console/state SOURCES console_state_test.cpp LIBS swimcap::console_http LABELS parser threads TIMEOUT 60)
swimcap_add_test(console/server SOURCES console_server_test.cpp LIBS swimcap::console LABELS parser threads TIMEOUT 120)
set_source_files_properties(console_server_test.cpp PROPERTIES COMPILE_OPTIONS "${console_asio_opts}")

# Test tool: the console over a scripted session with known camera counts and drops, for the
# tiles browser test (tests/console/tiles_test.sh).
if(SWIMCAP_BUILD_TESTS)
  swimcap_add_executable(console_fake_session SOURCES console_fake_session.cpp LIBS swimcap::console CLI11::CLI11)
  set_source_files_properties(console_fake_session.cpp PROPERTIES COMPILE_OPTIONS "${console_asio_opts}")
endif()

# End to end in headless Chromium (tests/console/); 77 = SKIP without chromium/node_modules.
swimcap_add_script_test(console/browser
  COMMAND ${PROJECT_SOURCE_DIR}/tests/console/browser_test.sh ${PROJECT_BINARY_DIR}
  LABELS browser TIMEOUT 180)
if(SWIMCAP_BUILD_TESTS)
  set_tests_properties(console/browser PROPERTIES SKIP_RETURN_CODE 77)
endif()
# The tiles (per-camera counts, drops amber/red, per-camera take log) against the scripted
# session above: known numbers, no nodes, about 10 s.
swimcap_add_script_test(console/tiles
  COMMAND ${PROJECT_SOURCE_DIR}/tests/console/tiles_test.sh ${PROJECT_BINARY_DIR}
  LABELS browser TIMEOUT 120)
if(SWIMCAP_BUILD_TESTS)
  set_tests_properties(console/tiles PROPERTIES SKIP_RETURN_CODE 77)
endif()
# make demo-console's bounded run (deploy/demo/console_demo.sh --headless): a live session of
# 3 nodes x 2 rendered sim cameras, a take from the REST API, screenshots by headless Chromium
# into <build>/demo-console/console.png, the take log and the files on disk checked.
swimcap_add_script_test(console/demo
  COMMAND env DEMO_CONSOLE_OUT=${PROJECT_BINARY_DIR}/demo-console DEMO_CONSOLE_REQUIRE_SCREENSHOTS=1
          ${PROJECT_SOURCE_DIR}/deploy/demo/console_demo.sh ${PROJECT_BINARY_DIR} --headless 2
  LABELS browser TIMEOUT 240)
if(SWIMCAP_BUILD_TESTS)
  set_tests_properties(console/demo PROPERTIES SKIP_RETURN_CODE 77)
endif()

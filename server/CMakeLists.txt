# server/: swimcap-server daemon and swimcapctl (issue 5). Pure session bookkeeping
# (take state machine, node registry) is its own small library so it is tested alone.
swimcap_add_library(server_session
  SOURCES take_state.cpp node_registry.cpp
  PUBLIC_LIBS swimcap::common)
swimcap_add_test(server/take_state SOURCES take_state_test.cpp LIBS swimcap::server_session)
swimcap_add_test(server/node_registry SOURCES node_registry_test.cpp LIBS swimcap::server_session)

swimcap_add_library(server_clock
  SOURCES clock_responder.cpp
  PUBLIC_LIBS swimcap::clocksync swimcap::proto)
swimcap_add_test(server/clock_sync_loopback SOURCES clock_sync_loopback_test.cpp
  LIBS swimcap::server_clock swimcap::clocksync LABELS threads)

swimcap_add_library(server_daemon
  SOURCES control_channel.cpp session_server.cpp
  PUBLIC_LIBS swimcap::server_session swimcap::server_clock swimcap::proto nlohmann_json::nlohmann_json
              swimcap::capture  # format names in status (capture/camera.h)
  PRIVATE_LIBS OpenSSL::Crypto Boost::boost toml11::toml11 fmt::fmt)
swimcap_add_executable(swimcap-server SOURCES server_main.cpp server_check.cpp
  LIBS swimcap::server_daemon swimcap::preflight_command CLI11::CLI11 fmt::fmt)
swimcap_add_executable(swimcapctl SOURCES ctl_main.cpp LIBS swimcap::server_daemon CLI11::CLI11)
# Boost.Asio (and CLI11 inlined into std::string) trip GCC 12's -Wnull-dereference inside Boost's own headers.
set(h5_asio_flags -Wno-null-dereference)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND SWIMCAP_SANITIZE MATCHES "thread")
  # Asio's atomic_thread_fence is not instrumented by TSan; GCC 12 says so with -Wtsan.
  list(APPEND h5_asio_flags -Wno-tsan)
endif()
set_source_files_properties(session_server.cpp server_main.cpp server_check.cpp ctl_main.cpp PROPERTIES
  COMPILE_OPTIONS "${h5_asio_flags}")
swimcap_add_test(server/session_server SOURCES session_server_test.cpp
  LIBS swimcap::server_daemon LABELS parser threads)

# Operator console (server/console/, h6): HTTP + WebSocket library, linked into swimcap-server.
add_subdirectory(console)
target_link_libraries(swimcap-server PRIVATE swimcap::console)
target_compile_definitions(swimcap-server PRIVATE SWIMCAP_DEFAULT_WEB_ROOT="${CMAKE_CURRENT_SOURCE_DIR}/web")

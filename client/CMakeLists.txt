# client: see docs/ and DESIGN.md. Targets are added by the issues that build this module.

# --- h5-net: networked part of swimcap-client (clock sync, server session) ---
foreach(h5_dir clocksync session)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${h5_dir}/CMakeLists.txt)
    add_subdirectory(${h5_dir})
  endif()
endforeach()
# `swimcap-client session ...` (client/main.cpp dispatches to it).
if(TARGET swimcap_client_session_command)
  set(SWIMCAP_CLIENT_SESSION_LIB swimcap::client_session_command)
endif()

# --- h4a-capture: the swimcap-client executable and its standalone `record` command ---
swimcap_add_library(client_record
  SOURCES node_config.cpp record_command.cpp
  PUBLIC_LIBS swimcap::capture_recording swimcap::common
  PRIVATE_LIBS fmt::fmt)
swimcap_add_executable(swimcap-client SOURCES main.cpp
  LIBS swimcap::client_record swimcap::capture_backends CLI11::CLI11 ${SWIMCAP_CLIENT_SESSION_LIB})
target_link_libraries(swimcap-client PRIVATE swimcap::preflight_command)  # h11-deploy: --check
swimcap_add_test(client/node_config SOURCES node_config_test.cpp LIBS swimcap::client_record LABELS parser)
# GCC 12 reports a false -Wnull-dereference inside CLI11's inlined std::string code.
set_source_files_properties(main.cpp PROPERTIES COMPILE_OPTIONS "-Wno-null-dereference")
if(SWIMCAP_BUILD_TESTS)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/capture ${PROJECT_BINARY_DIR}/tests/capture)
endif()

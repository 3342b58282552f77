# client/session/: the node's session with swimcap-server (TCP control, triggers, take
# recording through capture/recording) with the node config's cameras from the capture
# backend registry (client/node_config.h).
swimcap_add_library(client_session
  SOURCES observed_camera.cpp take_stats.cpp discovery.cpp node_session.cpp
  PUBLIC_LIBS swimcap::clocksync swimcap::capture swimcap::capture_recording swimcap::proto swimcap::client_record
  PRIVATE_LIBS nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs fmt::fmt)
swimcap_add_library(client_session_command SOURCES session_command.cpp
  PUBLIC_LIBS swimcap::client_session PRIVATE_LIBS CLI11::CLI11 swimcap::preflight)
swimcap_add_executable(swimcap-client-session SOURCES session_main.cpp
  LIBS swimcap::client_session_command swimcap::capture_backends)
# GCC 12 reports a false -Wnull-dereference inside CLI11's inlined std::string code.
set_source_files_properties(session_command.cpp PROPERTIES COMPILE_OPTIONS "-Wno-null-dereference")
swimcap_add_test(client/take_stats SOURCES take_stats_test.cpp LIBS swimcap::client_session LABELS parser)
swimcap_add_test(client/observed_camera SOURCES observed_camera_test.cpp
  LIBS swimcap::client_session "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_testpattern>" LABELS threads)
swimcap_add_test(client/take_parts SOURCES take_parts_test.cpp
  LIBS swimcap::client_session "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_testpattern>" LABELS threads parser)

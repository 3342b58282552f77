# client/session/: the node's session with swimcap-server (TCP control, triggers, take
# recording through capture/recording) and the timing sim camera used by the net tests.
swimcap_add_library(client_session
  SOURCES sim_clock_camera.cpp node_session.cpp
  PUBLIC_LIBS swimcap::clocksync swimcap::capture swimcap::capture_recording swimcap::proto
  PRIVATE_LIBS nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs fmt::fmt)
swimcap_add_library(client_session_command SOURCES session_command.cpp
  PUBLIC_LIBS swimcap::client_session PRIVATE_LIBS CLI11::CLI11)
swimcap_add_executable(swimcap-client-session SOURCES session_main.cpp
  LIBS swimcap::client_session_command)
# GCC 12 reports a false -Wnull-dereference inside CLI11's inlined std::string code.
set_source_files_properties(session_command.cpp PROPERTIES COMPILE_OPTIONS "-Wno-null-dereference")

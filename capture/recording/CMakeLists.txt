# capture/recording: grab -> bounded queue -> writer per camera, media writers, the take
# recorder, and the reader the processor uses (swimcap::capture_recording).
add_subdirectory(sidecar)

swimcap_add_library(capture_recording
  SOURCES clock_mapping.cpp media_writer.cpp camera_recorder.cpp disk_space.cpp take_recorder.cpp take_reader.cpp
  PUBLIC_LIBS swimcap::capture swimcap::capture_sidecar swimcap::clock
  PRIVATE_LIBS PkgConfig::LIBAV spdlog::spdlog)

target_compile_definitions(swimcap_capture_recording PRIVATE SWIMCAP_VERSION="${PROJECT_VERSION}")

swimcap_add_test(capture/media_writer SOURCES media_writer_test.cpp
  LIBS swimcap::capture_recording PkgConfig::LIBAV)

swimcap_add_test(capture/recorder SOURCES recorder_test.cpp
  LIBS swimcap::capture_recording swimcap::capture_testpattern LABELS threads TIMEOUT 120)

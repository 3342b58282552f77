# capture/backends/: the hardware camera backends, each its own static library registered
# whole-archive into swimcap::capture_backends (see capture/CMakeLists.txt), plus the
# libusb hotplug monitor. Options: SWIMCAP_WITH_ARAVIS / _V4L2 / _DV1394 (capture/).
# Their third-party libraries are looked up here, only when the backend is enabled.

# The fuzz preset (SWIMCAP_FUZZ_ONLY) needs only the DIF assembler and its fuzzer; it has
# no swimcap::capture. Enabled when the top level adds capture/backends under FUZZ_ONLY.
if(SWIMCAP_FUZZ_ONLY)
  swimcap_add_library(capture_dif
    SOURCES dv1394/dif_frame_assembler.cpp
    PUBLIC_LIBS swimcap::common fmt::fmt)
  swimcap_add_fuzzer(dif_frame_assembler SOURCES dv1394/dif_frame_assembler_fuzzer.cpp
    LIBS swimcap::capture_dif)
  return()
endif()

# Pure helpers shared by the backends: sequence-gap tracking, host clock conversion.
swimcap_add_library(capture_backend_support
  SOURCES support/sequence_tracker.cpp support/host_clock.cpp
  PUBLIC_LIBS swimcap::common spdlog::spdlog)
swimcap_add_test(capture/backend_support SOURCES support/sequence_tracker_test.cpp
  support/host_clock_test.cpp LIBS swimcap::capture_backend_support)

if(SWIMCAP_WITH_ARAVIS)
  pkg_check_modules(SWIMCAP_ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
  # The pure part (options, formats, buffer accounting) is its own library so its unit
  # test links without the registrar.
  swimcap_add_library(capture_aravis_support
    SOURCES aravis/aravis_support.cpp
    PUBLIC_LIBS swimcap::capture swimcap::capture_backend_support PkgConfig::SWIMCAP_ARAVIS)
  swimcap_add_camera_backend(aravis
    SOURCES aravis/aravis_camera.cpp
    PRIVATE_LIBS swimcap::capture_aravis_support)
  swimcap_add_test(capture/aravis_support SOURCES aravis/aravis_support_test.cpp
    LIBS swimcap::capture_aravis_support)
  # Cross-process: a real GigE Vision peer (arv-fake-gv-camera-0.8) on 127.0.0.1.
  find_program(SWIMCAP_ARV_FAKE_CAMERA arv-fake-gv-camera-0.8)
  if(SWIMCAP_BUILD_TESTS)
    swimcap_add_test(backends/aravis_fake_camera
      SOURCES ${PROJECT_SOURCE_DIR}/tests/backends/aravis_fake_camera_test.cpp
              ${PROJECT_SOURCE_DIR}/tests/backends/child_process.cpp
      LIBS "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_aravis>" swimcap::capture_aravis_support
      LABELS threads
      TIMEOUT 180)
    target_compile_definitions(test_backends_aravis_fake_camera PRIVATE
      SWIMCAP_ARV_FAKE_CAMERA="${SWIMCAP_ARV_FAKE_CAMERA}")
    # Only one fake camera may answer discovery on 127.0.0.1 at a time.
    set_tests_properties(backends/aravis_fake_camera PROPERTIES RESOURCE_LOCK fake_gige)
  endif()
endif()

if(SWIMCAP_WITH_DV1394)
  pkg_check_modules(SWIMCAP_IEC61883 REQUIRED IMPORTED_TARGET libiec61883 libraw1394)
  # DIF assembly and checking: pure, no bus library, fuzzable.
  swimcap_add_library(capture_dif
    SOURCES dv1394/dif_frame_assembler.cpp
    PUBLIC_LIBS swimcap::common fmt::fmt)
  if(SWIMCAP_BUILD_TESTS)
    pkg_check_modules(SWIMCAP_BACKENDS_LIBAV REQUIRED IMPORTED_TARGET libavcodec libavutil)
    swimcap_add_test(capture/dif_frame_assembler SOURCES dv1394/dif_frame_assembler_test.cpp
      LIBS swimcap::capture_dif PkgConfig::SWIMCAP_BACKENDS_LIBAV
      LABELS parser)
  endif()
  swimcap_add_fuzzer(dif_frame_assembler SOURCES dv1394/dif_frame_assembler_fuzzer.cpp
    LIBS swimcap::capture_dif)
  swimcap_add_camera_backend(dv1394
    SOURCES dv1394/dv1394_camera.cpp
    PRIVATE_LIBS swimcap::capture_dif PkgConfig::SWIMCAP_IEC61883)
  swimcap_add_test(capture/dv1394_camera SOURCES dv1394/dv1394_camera_test.cpp
    LIBS "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_dv1394>"
    LABELS threads)
endif()

if(SWIMCAP_WITH_V4L2)
  # Kernel UAPI headers only (linux-libc-dev); no library.
  swimcap_add_library(capture_v4l2_support
    SOURCES v4l2/v4l2_support.cpp
    PUBLIC_LIBS swimcap::capture swimcap::capture_backend_support)
  swimcap_add_camera_backend(v4l2
    SOURCES v4l2/v4l2_camera.cpp
    PRIVATE_LIBS swimcap::capture_v4l2_support)
  swimcap_add_test(capture/v4l2_support SOURCES v4l2/v4l2_support_test.cpp
    LIBS swimcap::capture_v4l2_support)
  swimcap_add_test(capture/v4l2_camera SOURCES v4l2/v4l2_camera_test.cpp
    LIBS "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_v4l2>" swimcap::capture_v4l2_support
    LABELS threads)
endif()

# USB camera attach/detach (libusb hotplug): not a camera backend, used by the client.
pkg_check_modules(SWIMCAP_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
swimcap_add_library(capture_usb_hotplug
  SOURCES hotplug/usb_hotplug.cpp
  PUBLIC_LIBS swimcap::common
  PRIVATE_LIBS swimcap::capture_backend_support PkgConfig::SWIMCAP_LIBUSB)
swimcap_add_test(capture/usb_hotplug SOURCES hotplug/usb_hotplug_test.cpp
  LIBS swimcap::capture_usb_hotplug PkgConfig::SWIMCAP_LIBUSB
  LABELS threads)

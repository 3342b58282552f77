# capture/: the Camera interface and backend registry (swimcap::capture), the camera
# backends (each its own static library), and recording (capture/recording/).
option(SWIMCAP_WITH_ARAVIS "Build the aravis (GigE/USB3 Vision) camera backend" ON)
option(SWIMCAP_WITH_V4L2 "Build the v4l2 camera backend" ON)
option(SWIMCAP_WITH_DV1394 "Build the dv1394 (FireWire DV) camera backend" ON)

swimcap_add_library(capture
  SOURCES camera.cpp
  PUBLIC_LIBS swimcap::common)

swimcap_add_test(capture/camera SOURCES camera_test.cpp LIBS swimcap::capture)

# swimcap::capture_backends: link this to get every enabled backend in a binary.
# Backends register themselves from a static initializer (SWIMCAP_REGISTER_CAMERA_BACKEND),
# which a linker drops from a static archive nobody references, so every backend is
# linked WHOLE_ARCHIVE through this one target. Link swimcap::capture_backends only;
# never link a backend library directly as well (CMake refuses mixed link features).
add_library(swimcap_capture_backends INTERFACE)
add_library(swimcap::capture_backends ALIAS swimcap_capture_backends)
target_link_libraries(swimcap_capture_backends INTERFACE swimcap::capture)

#   swimcap_add_camera_backend(<name> SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
#     -> static library swimcap_capture_<name> (alias swimcap::capture_<name>) linking
#        swimcap::capture, added whole-archive to swimcap::capture_backends.
function(swimcap_add_camera_backend name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  swimcap_add_library(capture_${name}
    SOURCES ${ARG_SOURCES}
    PUBLIC_LIBS swimcap::capture ${ARG_PUBLIC_LIBS}
    PRIVATE_LIBS ${ARG_PRIVATE_LIBS})
  get_target_property(type swimcap_capture_${name} TYPE)
  if(NOT type STREQUAL "STATIC_LIBRARY")
    message(FATAL_ERROR "camera backend ${name} must be a static library (got ${type})")
  endif()
  target_link_libraries(swimcap_capture_backends INTERFACE
      "$<LINK_LIBRARY:WHOLE_ARCHIVE,swimcap_capture_${name}>")
  set_property(GLOBAL APPEND PROPERTY SWIMCAP_CAMERA_BACKENDS ${name})
endfunction()

# The built-in synthetic backend (no hardware, injectable faults).
add_subdirectory(testpattern)

# Backends: capture/sim/ always; capture/backends/ either as one folder with its own
# CMakeLists.txt (which checks the SWIMCAP_WITH_* options) or one folder per backend.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim/CMakeLists.txt)
  add_subdirectory(sim)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/backends/CMakeLists.txt)
  add_subdirectory(backends)
else()
  foreach(backend aravis v4l2 dv1394)
    string(TOUPPER ${backend} upper)
    if(SWIMCAP_WITH_${upper} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/backends/${backend}/CMakeLists.txt)
      add_subdirectory(backends/${backend})
    endif()
  endforeach()
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/recording/CMakeLists.txt)
  add_subdirectory(recording)
endif()

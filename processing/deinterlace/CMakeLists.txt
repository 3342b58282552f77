# processing/deinterlace: bob to 50 fields/s through libavfilter (yadif/bwdif send_field),
# field-native extraction (half height, CameraModel::ForField), field order probing; one
# camera's pictures from a take, a video file or an image folder (media_source.h); the
# take-level stage (deinterlace_stage.h) and the `swimcap-process deinterlace` CLI.
swimcap_add_library(process_deinterlace
  SOURCES deinterlace.cpp media_source.cpp deinterlace_stage.cpp deinterlace_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::capture swimcap::capture_sidecar swimcap::process_io swimcap::process_timing
    opencv_core CLI11::CLI11
  PRIVATE_LIBS swimcap::capture_recording opencv_imgproc opencv_imgcodecs opencv_videoio
    fmt::fmt PkgConfig::LIBAV PkgConfig::LIBAVFILTER)

if(TARGET swimcap_sim)
  swimcap_add_test(processing/deinterlace_sim SOURCES deinterlace_test.cpp
    LIBS swimcap::process_deinterlace swimcap::sim opencv_imgproc TIMEOUT 120)
endif()
swimcap_add_test(processing/deinterlace_stage SOURCES deinterlace_stage_test.cpp
  LIBS swimcap::process_deinterlace swimcap::capture_sidecar swimcap::capture_recording opencv_imgproc fmt::fmt LABELS parser TIMEOUT 60)

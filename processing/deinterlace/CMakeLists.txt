# processing/deinterlace: bob to 50 fields/s through libavfilter (yadif/bwdif send_field),
# field-native extraction (half height, CameraModel::ForField), field order probing.
swimcap_add_library(process_deinterlace
  SOURCES deinterlace.cpp
  PUBLIC_LIBS swimcap::common swimcap::capture swimcap::process_io opencv_core
  PRIVATE_LIBS opencv_imgproc fmt::fmt PkgConfig::LIBAV PkgConfig::LIBAVFILTER)

if(TARGET swimcap_sim)
  swimcap_add_test(processing/deinterlace_sim SOURCES deinterlace_test.cpp
    LIBS swimcap::process_deinterlace swimcap::sim opencv_imgproc TIMEOUT 120)
endif()

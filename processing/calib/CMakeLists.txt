swimcap_add_library(process_calib
  SOURCES least_squares.cpp projection.cpp board.cpp intrinsics.cpp control_points.cpp
    extrinsics.cpp underwater.cpp underwater_calibration.cpp toml_export.cpp
    calib_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::process_io Eigen3::Eigen opencv_core CLI11::CLI11
  PRIVATE_LIBS opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_videoio)

# The tests share the simulator's pool6 rig and markers (synthetic_rig_for_test.h).
if(TARGET swimcap_sim)
  swimcap_add_test(processing/calib_intrinsics SOURCES intrinsics_test.cpp
    LIBS swimcap::process_calib swimcap::sim opencv_imgcodecs)
  swimcap_add_test(processing/calib_extrinsics SOURCES extrinsics_test.cpp
    LIBS swimcap::process_calib swimcap::sim LABELS parser)
  swimcap_add_test(processing/calib_underwater SOURCES underwater_test.cpp LIBS swimcap::process_calib swimcap::sim)
  swimcap_add_test(processing/calib_toml_export SOURCES toml_export_test.cpp
    LIBS swimcap::process_calib swimcap::sim toml11::toml11)
  swimcap_add_test(processing/calib_sim SOURCES sim_board_test.cpp LIBS swimcap::process_calib swimcap::sim)
endif()

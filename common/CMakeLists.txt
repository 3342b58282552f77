swimcap_add_library(common
  SOURCES time.cpp result.cpp camera.cpp rig_file.cpp atomic_file.cpp config.cpp log.cpp
          json_file.cpp
  PUBLIC_LIBS fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads Eigen3::Eigen
  PRIVATE_LIBS opencv_core toml11::toml11)

swimcap_add_test(common/time SOURCES time_test.cpp LIBS swimcap::common)
swimcap_add_test(common/result SOURCES result_test.cpp LIBS swimcap::common)
swimcap_add_test(common/camera SOURCES camera_test.cpp LIBS swimcap::common opencv_core opencv_calib3d)
swimcap_add_test(common/rig_file SOURCES rig_file_test.cpp LIBS swimcap::common opencv_core LABELS parser)
swimcap_add_fuzzer(rig SOURCES rig_fuzzer.cpp LIBS swimcap::common)
swimcap_add_test(common/config SOURCES config_test.cpp LIBS swimcap::common LABELS parser)
swimcap_add_fuzzer(config SOURCES config_fuzzer.cpp LIBS swimcap::common)
swimcap_add_test(common/log SOURCES log_test.cpp LIBS swimcap::common LABELS threads)
swimcap_add_test(common/json_file SOURCES json_file_test.cpp LIBS swimcap::common LABELS parser)
add_subdirectory(clock)
add_subdirectory(body)
add_subdirectory(preflight)

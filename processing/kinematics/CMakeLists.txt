# processing/kinematics: trajectories, velocities, Grood & Suntay angles, phase markers,
# .trc export and RMSD comparison.
swimcap_add_library(process_kinematics
  SOURCES kinematics.cpp kinematics_stage.cpp kinematics_commands.cpp coregistration.cpp
  PUBLIC_LIBS swimcap::common swimcap::body swimcap::process_io swimcap::process_track Eigen3::Eigen
  PRIVATE_LIBS fmt::fmt CLI11::CLI11)

swimcap_add_test(processing/kinematics SOURCES kinematics_test.cpp
  LIBS swimcap::process_kinematics LABELS parser TIMEOUT 60)
swimcap_add_test(processing/kinematics_stage SOURCES kinematics_stage_test.cpp
  LIBS swimcap::process_kinematics LABELS parser TIMEOUT 60)
swimcap_add_test(processing/kinematics_coregistration SOURCES coregistration_test.cpp
  LIBS swimcap::process_kinematics LABELS parser TIMEOUT 60)
# h-model: issue #9's gait flexion accuracy on a sim gaitlab8 take (exact silhouettes,
# 1 cm carving, gait chain through the track stage, kinematics stage angles).
if(TARGET swimcap_sim)
  swimcap_add_test(processing/kinematics_gait
    SOURCES gait_flexion_test.cpp ../model/gaitlab_test_support.cpp ../hull/hull_test_scenes.cpp
    LIBS swimcap::process_kinematics swimcap::process_hull swimcap::sim fmt::fmt TIMEOUT 180)
endif()
# h-model: co-registration over files (coregistration_stage.h) and its CLI
# (`swimcap-process coregister [apply]`).
target_sources(swimcap_process_kinematics PRIVATE coregistration_stage.cpp coregistration_files.cpp
  coregistration_commands.cpp)
target_link_libraries(swimcap_process_kinematics PRIVATE nlohmann_json::nlohmann_json)
swimcap_add_test(processing/kinematics_coregistration_stage SOURCES coregistration_stage_test.cpp
  LIBS swimcap::process_kinematics fmt::fmt LABELS parser TIMEOUT 60)

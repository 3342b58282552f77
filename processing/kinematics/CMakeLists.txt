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

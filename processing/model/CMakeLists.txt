# processing/model: subject-specific body models -- the parametric humanoid fitted to a
# static visual hull (`swimcap-process model fit`). The LM is processing/calib's.
swimcap_add_library(process_model
  SOURCES model_fit.cpp model_commands.cpp
  PUBLIC_LIBS swimcap::common swimcap::body swimcap::process_io Eigen3::Eigen
  PRIVATE_LIBS swimcap::process_calib fmt::fmt CLI11::CLI11)

# Sim: a 1.65 m subject with longer arms in the T pose on the gaitlab8 rig (exact
# silhouettes, 1 cm carving), fitted; the fitted model tracking the subject walking; bad
# inputs.
if(TARGET swimcap_sim)
  swimcap_add_test(processing/model_fit
    SOURCES model_fit_test.cpp gaitlab_test_support.cpp ../hull/hull_test_scenes.cpp
    LIBS swimcap::process_model swimcap::process_track swimcap::process_hull swimcap::sim fmt::fmt TIMEOUT 180)
endif()
if(TARGET swimcap-body-export)
  swimcap_add_script_test(processing/model_cli
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/model_cli_test.sh $<TARGET_FILE:swimcap-body-export>
            $<TARGET_FILE:swimcap-process>
    TIMEOUT 120)
endif()

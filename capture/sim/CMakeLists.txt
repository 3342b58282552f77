# capture/sim/: the simulated world (scene, renderer, DV encoding, clock model, pre-render
# cache, sim camera) in swimcap::sim, and the "sim" camera backend registration in
# swimcap::capture_sim (whole-archive through swimcap::capture_backends).
swimcap_add_library(sim
  SOURCES raycast.cpp scene.cpp renderer.cpp rigs.cpp world.cpp dv_encoder.cpp frame_renderer.cpp
          sim_clock.cpp prerender_cache.cpp sim_camera.cpp
  PUBLIC_LIBS swimcap::common swimcap::body swimcap::capture opencv_core opencv_imgproc Eigen3::Eigen
              nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_LIBS fmt::fmt PkgConfig::LIBAV)

if(COMMAND swimcap_add_camera_backend)
  swimcap_add_camera_backend(sim SOURCES sim_backend_register.cpp PUBLIC_LIBS swimcap::sim)
endif()

swimcap_add_test(sim/renderer SOURCES renderer_test.cpp LIBS swimcap::sim)
swimcap_add_test(sim/rigs SOURCES rigs_test.cpp LIBS swimcap::sim)
swimcap_add_test(sim/frame_renderer SOURCES frame_renderer_test.cpp LIBS swimcap::sim)
if(TARGET swimcap_capture_sim)
  swimcap_add_test(sim/camera SOURCES sim_camera_test.cpp LIBS swimcap::sim swimcap::capture_backends
    LABELS threads)
endif()

swimcap_add_executable(swimcap-sim SOURCES tools/sim_main.cpp
  LIBS swimcap::sim CLI11::CLI11 fmt::fmt opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
swimcap_add_script_test(sim/cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/sim_cli_test.sh $<TARGET_FILE:swimcap-sim>
  TIMEOUT 300)

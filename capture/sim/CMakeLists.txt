# capture/sim/: the simulated world (scene, renderer, DV encoding, clock model, pre-render
# cache, ground truth) in swimcap::sim, and the "sim" camera backend on top of it.
swimcap_add_library(sim
  SOURCES raycast.cpp scene.cpp renderer.cpp rigs.cpp world.cpp dv_encoder.cpp frame_renderer.cpp
  PUBLIC_LIBS swimcap::common swimcap::capture opencv_core opencv_imgproc Eigen3::Eigen
  PRIVATE_LIBS fmt::fmt PkgConfig::LIBAV)

swimcap_add_test(sim/renderer SOURCES renderer_test.cpp LIBS swimcap::sim)
swimcap_add_test(sim/frame_renderer SOURCES frame_renderer_test.cpp LIBS swimcap::sim)

# capture/sim/: the simulated world (scene, renderer, DV encoding, clock model, pre-render
# cache, ground truth) in swimcap::sim, and the "sim" camera backend on top of it.
swimcap_add_library(sim
  SOURCES raycast.cpp scene.cpp renderer.cpp rigs.cpp
  PUBLIC_LIBS swimcap::common opencv_core opencv_imgproc Eigen3::Eigen
  PRIVATE_LIBS fmt::fmt)

swimcap_add_test(sim/renderer SOURCES renderer_test.cpp LIBS swimcap::sim)

// Registers the "sim" backend with the capture registry (linked whole-archive through
// swimcap::capture_backends; see capture/CMakeLists.txt).
#include "capture/camera.h"
#include "capture/sim/sim_camera.h"

using swimcap::sim::SimBackend;
SWIMCAP_REGISTER_CAMERA_BACKEND("sim", SimBackend)

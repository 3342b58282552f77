// libFuzzer target `rig`: the rig file reader on arbitrary bytes. Besides "never crash",
// it checks a property: whatever the reader accepts, the writer writes and the reader
// reads back to the same rig.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/camera.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto rig = swimcap::ReadRigFromString(text, "fuzz.yaml");
  if (!rig.ok()) return 0;
  auto written = swimcap::WriteRigToString(*rig);
  if (!written.ok()) {  // accepted input must be writable
    std::fprintf(stderr, "accepted but not writable: %s\n", written.error().ToString().c_str());
    std::abort();
  }
  auto again = swimcap::ReadRigFromString(*written, "rewritten.yaml");
  if (!again.ok()) std::fprintf(stderr, "written but not readable: %s\n%s\n", again.error().ToString().c_str(), written->c_str());
  if (!again.ok() || again->cameras.size() != rig->cameras.size()) std::abort();
  for (std::size_t i = 0; i < rig->cameras.size(); ++i) {
    const auto& a = rig->cameras[i];
    const auto& b = again->cameras[i];
    if (a.name != b.name || a.intrinsics.fx != b.intrinsics.fx || a.intrinsics.cy != b.intrinsics.cy ||
        a.cam_from_world.rotation != b.cam_from_world.rotation ||
        a.cam_from_world.translation != b.cam_from_world.translation)
      std::abort();
  }
  return 0;
}

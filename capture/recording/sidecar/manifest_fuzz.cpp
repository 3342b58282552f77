// libFuzzer: manifest.json parser must reject any input with an error, never crash, and
// round-trip what it accepts.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "capture/recording/sidecar/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::capture::recording;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto parsed = ParseManifest(text, "fuzz.json");
  if (!parsed.ok()) return 0;
  auto again = ParseManifest(ManifestToJson(*parsed), "again.json");
  if (!again.ok() || !(*again == *parsed)) std::abort();
  return 0;
}

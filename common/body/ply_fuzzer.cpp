// libFuzzer target `ply`: ParsePly must never crash, and whatever it accepts must be a
// consistent mesh that encodes and parses again to the same topology and labels.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/body/ply.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  auto mesh = swimcap::body::ParsePly(input, "fuzz.ply");
  if (!mesh.ok()) return 0;
  if (!mesh->Check().ok()) __builtin_trap();
  // Re-encoding keeps topology and labels (coordinates are rounded to float32).
  for (auto& v : mesh->vertices) {
    if (v.cwiseAbs().maxCoeff() > 3e38) return 0;  // would overflow float32
  }
  for (auto& n : mesh->normals) {
    if (n.cwiseAbs().maxCoeff() > 3e38) return 0;
  }
  auto again = swimcap::body::ParsePly(swimcap::body::EncodePly(*mesh), "fuzz-again.ply");
  if (!again.ok() || again->triangles != mesh->triangles || again->segments != mesh->segments ||
      again->vertices.size() != mesh->vertices.size()) {
    __builtin_trap();
  }
  return 0;
}

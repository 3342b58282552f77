// libFuzzer target `coregistration`: the co-registration stage's two files
// (processing/kinematics/coregistration_files.cpp): the TOML marker map
// (`swimcap-process coregister --marker-map`) and COREG.json (`coregister apply
// --coregistration`), both read against the default humanoid. The first byte picks the
// reader (even: marker map, odd: COREG.json). Bad input throws processing::InputError
// naming the source; nothing else may escape. What the COREG.json reader accepted, the
// writer writes and the reader reads back: same segments and marker lists, the same
// transforms (rotations within 1e-9, translations exact).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "common/body/humanoid.h"
#include "processing/io/input_error.h"
#include "processing/kinematics/coregistration_files.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "coregistration: %s\n", what);
    std::abort();
  }
}

const swimcap::body::BodyModel& Model() {
  static const swimcap::body::BodyModel model = swimcap::body::DefaultHumanoid();
  return model;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  namespace pk = processing::kinematics;
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) {
    try {
      const auto definitions = pk::ParseMarkerMapToml(text, "fuzz.toml", Model());
      Require(!definitions.empty(), "an accepted marker map has no segment");
      for (const auto& d : definitions) Require(Model().FindSegment(d.segment) >= 0, "unknown segment accepted");
    } catch (const processing::InputError& e) {
      Require(e.file() == "fuzz.toml", "marker-map error does not name the file");
    }
    return 0;
  }
  kinematics::Coregistration first;
  try {
    first = pk::ParseCoregistration(text, "fuzz.json", Model());
  } catch (const processing::InputError& e) {
    Require(e.file() == "fuzz.json", "COREG.json error does not name the file");
    return 0;
  }
  const std::string written = pk::EncodeCoregistration(first);
  kinematics::Coregistration back;
  try {
    back = pk::ParseCoregistration(written, "written.json", Model());
  } catch (const processing::InputError& e) {
    std::fprintf(stderr, "coregistration: our own COREG.json is refused: %s\n", e.what());
    std::abort();
  }
  Require(back.definitions.size() == first.definitions.size(), "segment count changed");
  for (std::size_t i = 0; i < first.definitions.size(); ++i) {
    const auto& a = first.definitions[i];
    const auto& b = back.definitions[i];
    Require(a.segment == b.segment && a.origin == b.origin && a.y_from == b.y_from && a.y_to == b.y_to &&
                a.z_from == b.z_from && a.z_to == b.z_to,
            "a segment's marker lists changed");
    const Rigid3& ta = first.technical_from_anatomical[i];
    const Rigid3& tb = back.technical_from_anatomical[i];
    Require(ta.translation == tb.translation, "a translation changed");
    Require((ta.rotation - tb.rotation).cwiseAbs().maxCoeff() <= 1e-9, "a rotation changed");
  }
  return 0;
}

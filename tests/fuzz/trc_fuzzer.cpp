// libFuzzer target `trc`: the .trc reader (processing/kinematics/kinematics.cpp ParseTrc,
// which `swimcap-process kinematics --reference` and `compare` use on files from OpenSim /
// Pose2Sim) and a write-read round trip through our writer (EncodeTrc). Bad input throws
// processing::InputError naming the file; nothing else may escape. What the reader
// accepted, the writer writes and the reader reads back: same markers and frame count,
// times within a nanosecond per 2^50 of their size, points to the writer's 1e-6 m. Times
// travel as seconds in a double with 9 decimals, which keeps every nanosecond only up to
// 2^21 s (24 days of session time; beyond it a write-read cycle moves a time by up to
// 2^-52 of it, e.g. 256 ns at 2e9 s): within that, times come back exact and a second
// write is byte-identical to the first.
#include <cmath>
#include <cstddef>
#include <sstream>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "trc: %s\n", what);
    std::abort();
  }
}


}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  const std::string text(reinterpret_cast<const char*>(data), size);
  kinematics::TrajectorySet set;
  try {
    set = kinematics::ParseTrc(text, "fuzz.trc");
  } catch (const processing::InputError& e) {
    Require(e.file() == "fuzz.trc", "error does not name the file");
    return 0;
  }
  // The reader refuses times of 2^62 ns or more (F7: EncodeTrc's differences overflowed).
  for (const Duration& t : set.times) {
    Require(t.count() < (std::int64_t{1} << 62) && t.count() > -(std::int64_t{1} << 62), "a time beyond 2^62 ns was accepted");
  }
  std::string first;
  kinematics::TrajectorySet back;
  try {
    first = kinematics::EncodeTrc(set, "fuzz.trc");
    back = kinematics::ParseTrc(first, "written.trc");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    Require(false, "the reader rejects what the writer wrote of a set it accepted");
  }
  Require(back.trajectories.size() == set.trajectories.size(), "marker count differs");
  Require(back.times.size() == set.times.size(), "frame count differs");
  constexpr std::int64_t kExactNs = (std::int64_t{1} << 21) * 1'000'000'000;  // 2^21 s
  bool exact = true;
  for (std::size_t i = 0; i < set.times.size(); ++i) {
    const std::int64_t ns = set.times[i].count();
    exact = exact && ns < kExactNs && ns > -kExactNs;
    if (ns < kExactNs && ns > -kExactNs) Require(back.times[i] == set.times[i], "a time under 2^21 s changed");
    const double t = static_cast<double>(ns);
    const double tol = std::max(1.0, std::ldexp(std::abs(t), -50));
    Require(std::abs(static_cast<double>(back.times[i].count()) - t) <= tol, "a time differs");
  }
  for (std::size_t k = 0; k < set.trajectories.size(); ++k) {
    Require(back.trajectories[k].name == set.trajectories[k].name, "a marker name differs");
    for (std::size_t i = 0; i < set.times.size(); ++i) {
      for (int a = 0; a < 3; ++a) {
        const double v = set.trajectories[k].points[i][a], w = back.trajectories[k].points[i][a];
        Require(std::abs(v - w) <= 5.1e-7 + std::abs(v) * 1e-15, "a point differs by more than the writer's rounding");
      }
    }
  }
  std::string second;
  try {
    second = kinematics::EncodeTrc(back, "fuzz.trc");
  } catch (const std::exception& e) {
    Require(false, "the writer rejects a set the reader made of its own file");
  }
  if (exact) Require(second == first, "a second write differs from the first");
  return 0;
}

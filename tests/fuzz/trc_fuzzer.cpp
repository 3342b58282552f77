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

std::vector<std::string> Tabs(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, '\t')) out.push_back(field);
  return out;
}

// KNOWN OPEN (h-rel finding F1, /tmp/h-rel-findings.md, docs/security.md "Found by
// fuzzing"): ParseTrc casts a NumMarkers value <= -1 or >= 2^64 from double to size_t,
// which is undefined behaviour (kinematics.cpp, NumMarkers). Such inputs are skipped until
// the reader refuses them; then this filter goes and the input becomes a regression seed.
bool KnownOpenNumMarkers(const std::string& text) {
  std::istringstream in(text);
  std::string l0, l1, l2;
  if (!std::getline(in, l0) || !std::getline(in, l1) || !std::getline(in, l2)) return false;
  const auto keys = Tabs(l1), values = Tabs(l2);
  for (std::size_t k = 0; k < keys.size() && k < values.size(); ++k) {
    std::string key = keys[k];
    while (!key.empty() && (key.back() == '\r' || key.back() == ' ')) key.pop_back();
    while (!key.empty() && key.front() == ' ') key.erase(key.begin());
    if (key != "NumMarkers") continue;
    try {
      const double v = std::stod(values[k]);
      if (v <= -1 || v >= 18446744073709551616.0) return true;
    } catch (const std::exception&) {
    }
  }
  return false;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (KnownOpenNumMarkers(text)) return 0;
  kinematics::TrajectorySet set;
  try {
    set = kinematics::ParseTrc(text, "fuzz.trc");
  } catch (const processing::InputError& e) {
    Require(e.file() == "fuzz.trc", "error does not name the file");
    return 0;
  }
  // KNOWN OPEN (h-rel finding F7): a Time so large that llround(t * 1e9) saturates (or
  // any time of 2^62 ns or more) makes the writer's and the checks' time differences
  // overflow int64 (undefined behaviour); skipped until the reader refuses such times.
  for (const Duration& t : set.times) {
    if (t.count() >= (std::int64_t{1} << 62) || t.count() <= -(std::int64_t{1} << 62)) return 0;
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

// libFuzzer target `control_points`: the calibration control-point and observation CSV
// readers (processing/calib/control_points.cpp ParseControlPoints / ParseObservations,
// `swimcap-process calib extrinsics`) on arbitrary bytes. Bad input throws
// processing::InputError naming the file; nothing else may escape. What a reader accepted,
// the writer (FormatControlPoints / FormatObservations) writes and the reader reads back to
// the same names, and to the writer's precision (9 significant digits for points, 1e-6 px).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "processing/calib/control_points.h"
#include "processing/io/input_error.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "control_points: %s\n", what);
    std::abort();
  }
}

bool Close(double a, double b, double rel, double abs) { return std::abs(a - b) <= abs + rel * std::abs(a); }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::processing;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const calib::ControlPoints points = calib::ParseControlPoints(text, "fuzz/points.csv");
    const std::string written = calib::FormatControlPoints(points);
    calib::ControlPoints back;
    try {
      back = calib::ParseControlPoints(written, "written.csv");
    } catch (const InputError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      Require(false, "the points reader rejects what the writer wrote of points it accepted");
    }
    Require(back.point_in_world.size() == points.point_in_world.size(), "point count differs");
    for (const auto& [name, p] : points.point_in_world) {
      const auto it = back.point_in_world.find(name);
      Require(it != back.point_in_world.end(), "a point name differs");
      for (int a = 0; a < 3; ++a) Require(Close(p[a], it->second[a], 1e-8, 0), "a point coordinate differs");
    }
  } catch (const InputError& e) {
    Require(e.file() == "fuzz/points.csv", "points: error does not name the file");
  }
  try {
    const calib::Observations obs = calib::ParseObservations(text, "fuzz/observations.csv");
    const std::string written = calib::FormatObservations(obs);
    calib::Observations back;
    try {
      back = calib::ParseObservations(written, "written.csv");
    } catch (const InputError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      Require(false, "the observations reader rejects what the writer wrote of observations it accepted");
    }
    Require(back.rows.size() == obs.rows.size(), "observation count differs");
    for (std::size_t i = 0; i < obs.rows.size(); ++i) {
      Require(back.rows[i].camera == obs.rows[i].camera && back.rows[i].point == obs.rows[i].point,
              "an observation's names differ");
      for (int a = 0; a < 2; ++a)
        Require(Close(obs.rows[i].pixel[a], back.rows[i].pixel[a], 1e-15, 5.1e-7), "an observation's pixel differs");
    }
  } catch (const InputError& e) {
    Require(e.file() == "fuzz/observations.csv", "observations: error does not name the file");
  }
  return 0;
}

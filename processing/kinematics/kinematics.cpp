#include "processing/kinematics/kinematics.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::kinematics {
namespace {

double Seconds(Duration d) { return static_cast<double>(d.count()) * 1e-9; }

std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, '\t')) {
    while (!field.empty() && (field.back() == '\r' || field.back() == ' ')) field.pop_back();
    while (!field.empty() && field.front() == ' ') field.erase(field.begin());
    out.push_back(field);
  }
  return out;
}

double ParseNumber(const std::string& text, const std::string& source, int line, const std::string& what) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size() || !std::isfinite(v)) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    throw processing::InputError(source, fmt::format("line {}", line),
                                 fmt::format("{}: expected a number, got '{}'", what, text));
  }
}

}  // namespace

void TrajectorySet::Check() const {
  for (std::size_t i = 1; i < times.size(); ++i) {
    if (times[i] <= times[i - 1]) throw std::invalid_argument("TrajectorySet: times do not increase");
  }
  for (const auto& t : trajectories) {
    if (t.points.size() != times.size()) {
      throw std::invalid_argument("TrajectorySet: trajectory " + t.name + " has " + std::to_string(t.points.size()) +
                                  " points for " + std::to_string(times.size()) + " instants");
    }
  }
}

TrajectorySet JointCentreTrajectories(const body::BodyModel& model, const std::vector<Duration>& times,
                                      const std::vector<body::BodyPose>& poses,
                                      const std::vector<std::string>& joints) {
  if (times.size() != poses.size()) throw std::invalid_argument("JointCentreTrajectories: times and poses differ in size");
  TrajectorySet set;
  set.times = times;
  std::vector<int> segments;
  for (std::size_t s = 0; s < model.segments.size(); ++s) {
    if (model.segments[s].parent < 0) continue;
    const std::string& joint = model.segments[s].joint;
    if (!joints.empty() && std::find(joints.begin(), joints.end(), joint) == joints.end()) continue;
    segments.push_back(static_cast<int>(s));
    set.trajectories.push_back({joint, {}});
  }
  for (const std::string& j : joints) {
    if (model.FindJoint(j) < 0) throw std::invalid_argument("JointCentreTrajectories: unknown joint " + j);
  }
  for (const auto& pose : poses) {
    for (std::size_t k = 0; k < segments.size(); ++k) {
      set.trajectories[k].points.push_back(pose.world_from_segment.at(segments[k]).translation);
    }
  }
  set.Check();
  return set;
}

std::vector<double> FiltFiltButterworth(const std::vector<double>& signal, double rate_hz, double cutoff_hz) {
  if (!(cutoff_hz > 0) || !(cutoff_hz < 0.5 * rate_hz)) {
    throw std::invalid_argument(fmt::format("Butterworth: cutoff {} Hz must be in (0, {} Hz)", cutoff_hz, 0.5 * rate_hz));
  }
  const std::size_t n = signal.size();
  if (n < 3) return signal;
  // Winter (2009) sec. 3.4.4: the cutoff of each pass is raised by 1/0.802 so that the
  // forward-backward (4th order) filter has its -3 dB point at cutoff_hz.
  const double wc = std::tan(std::numbers::pi * std::min(cutoff_hz / 0.802, 0.49 * rate_hz) / rate_hz);
  const double k1 = std::sqrt(2.0) * wc, k2 = wc * wc;
  const double a0 = k2 / (1 + k1 + k2), a1 = 2 * a0, a2 = a0;
  const double k3 = 2 * a0 / k2;
  const double b1 = -2 * a0 + k3, b2 = 1 - 2 * a0 - k3;
  const std::size_t pad = std::min<std::size_t>(n - 1, 20);
  std::vector<double> x;
  x.reserve(n + 2 * pad);
  for (std::size_t i = pad; i >= 1; --i) x.push_back(2 * signal[0] - signal[i]);
  x.insert(x.end(), signal.begin(), signal.end());
  for (std::size_t i = 1; i <= pad; ++i) x.push_back(2 * signal[n - 1] - signal[n - 1 - i]);
  auto pass = [&](std::vector<double>& v) {
    std::vector<double> y(v.size());
    y[0] = v[0];
    y[1] = v[1];
    for (std::size_t i = 2; i < v.size(); ++i) {
      y[i] = a0 * v[i] + a1 * v[i - 1] + a2 * v[i - 2] + b1 * y[i - 1] + b2 * y[i - 2];
    }
    v.swap(y);
  };
  pass(x);
  std::reverse(x.begin(), x.end());
  pass(x);
  std::reverse(x.begin(), x.end());
  return {x.begin() + static_cast<std::ptrdiff_t>(pad), x.begin() + static_cast<std::ptrdiff_t>(pad + n)};
}

TrajectorySet Velocities(const TrajectorySet& positions, VelocityMethod method, double cutoff_hz) {
  positions.Check();
  const std::size_t n = positions.times.size();
  TrajectorySet out;
  out.times = positions.times;
  if (n < 2) throw std::invalid_argument("Velocities: need at least 2 instants");
  const double dt = Seconds(positions.times[n - 1] - positions.times[0]) / static_cast<double>(n - 1);
  if (method == VelocityMethod::kButterworth) {
    for (std::size_t i = 1; i < n; ++i) {
      if (std::abs(Seconds(positions.times[i] - positions.times[i - 1]) - dt) > 1e-3 * dt) {
        throw std::invalid_argument("Velocities: Butterworth needs uniform sampling");
      }
    }
  }
  for (const auto& trajectory : positions.trajectories) {
    std::vector<Eigen::Vector3d> p = trajectory.points;
    if (method == VelocityMethod::kButterworth) {
      for (int axis = 0; axis < 3; ++axis) {
        std::vector<double> v(n);
        for (std::size_t i = 0; i < n; ++i) v[i] = p[i][axis];
        v = FiltFiltButterworth(v, 1.0 / dt, cutoff_hz);
        for (std::size_t i = 0; i < n; ++i) p[i][axis] = v[i];
      }
    }
    Trajectory velocity{trajectory.name, std::vector<Eigen::Vector3d>(n)};
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? i : i + 1;
      velocity.points[i] = (p[b] - p[a]) / Seconds(positions.times[b] - positions.times[a]);
    }
    out.trajectories.push_back(std::move(velocity));
  }
  return out;
}

std::vector<body::ClinicalAngles> JointAngles(const body::BodyModel& model, const body::BodyPose& pose) {
  if (pose.world_from_segment.size() != model.segments.size()) {
    throw std::invalid_argument("JointAngles: pose has the wrong number of segments");
  }
  std::vector<body::ClinicalAngles> angles(model.segments.size());
  for (std::size_t s = 0; s < model.segments.size(); ++s) {
    const int p = model.segments[s].parent;
    if (p < 0) continue;
    const Eigen::Matrix3d parent_from_segment =
        pose.world_from_segment[p].rotation.transpose() * pose.world_from_segment[s].rotation;
    angles[s] = body::ClinicalFromJointRotation(model.segments[s], parent_from_segment);
  }
  return angles;
}

std::vector<PhaseMarker> SignChanges(const std::vector<Duration>& times, const std::vector<Eigen::Vector3d>& velocity,
                                     int axis, double dead_band) {
  if (times.size() != velocity.size()) throw std::invalid_argument("SignChanges: sizes differ");
  if (axis < 0 || axis > 2) throw std::invalid_argument("SignChanges: axis must be 0, 1 or 2");
  std::vector<PhaseMarker> markers;
  int last_sign = 0;
  std::size_t last_index = 0;
  for (std::size_t i = 0; i < velocity.size(); ++i) {
    const double v = velocity[i][axis];
    if (std::abs(v) <= dead_band) continue;
    const int sign = v > 0 ? 1 : -1;
    if (last_sign != 0 && sign != last_sign) {
      const double v0 = velocity[last_index][axis];
      const double f = v0 / (v0 - v);
      const auto span = static_cast<double>((times[i] - times[last_index]).count());
      markers.push_back({times[last_index] + Duration(static_cast<std::int64_t>(std::llround(f * span))), axis, sign});
    }
    last_sign = sign;
    last_index = i;
  }
  return markers;
}

std::string EncodeTrc(const TrajectorySet& set, const std::string& file_name) {
  set.Check();
  const std::size_t n = set.times.size();
  const double rate = n > 1 ? static_cast<double>(n - 1) / Seconds(set.times[n - 1] - set.times[0]) : 0;
  std::string out = fmt::format("PathFileType\t4\t(X/Y/Z)\t{}\n", file_name);
  out += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  out += fmt::format("{:.6g}\t{:.6g}\t{}\t{}\tm\t{:.6g}\t1\t{}\n", rate, rate, n, set.trajectories.size(), rate, n);
  out += "Frame#\tTime";
  for (const auto& t : set.trajectories) out += "\t" + t.name + "\t\t";
  out += "\n\t";
  for (std::size_t k = 0; k < set.trajectories.size(); ++k) out += fmt::format("\tX{0}\tY{0}\tZ{0}", k + 1);
  out += "\n\n";
  for (std::size_t i = 0; i < n; ++i) {
    out += fmt::format("{}\t{:.9f}", i + 1, Seconds(set.times[i]));
    for (const auto& t : set.trajectories) {
      out += fmt::format("\t{:.6f}\t{:.6f}\t{:.6f}", t.points[i].x(), t.points[i].y(), t.points[i].z());
    }
    out += "\n";
  }
  return out;
}

void WriteTrcFile(const TrajectorySet& set, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  const std::string name = path.substr(path.find_last_of('/') + 1);
  out << EncodeTrc(set, name);
  if (!out) throw processing::InputError(path, "", "cannot write the file");
}

TrajectorySet ParseTrc(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  if (lines.size() < 5 || lines[0].rfind("PathFileType", 0) != 0) {
    throw processing::InputError(source, "line 1", "not a .trc file (expected PathFileType header)");
  }
  const auto keys = SplitTabs(lines[1]), values = SplitTabs(lines[2]);
  double unit_scale = 1;
  std::size_t markers = 0;
  for (std::size_t k = 0; k < keys.size() && k < values.size(); ++k) {
    if (keys[k] == "Units") {
      if (values[k] == "mm") unit_scale = 1e-3;
      else if (values[k] != "m") throw processing::InputError(source, "line 3", "Units: expected m or mm, got '" + values[k] + "'");
    }
    if (keys[k] == "NumMarkers") {
      // Range-checked before the cast: a negative or huge count was undefined behaviour.
      const double n = ParseNumber(values[k], source, 3, "NumMarkers");
      if (!(n >= 0 && n <= 100000) || n != std::floor(n)) {
        throw processing::InputError(source, "line 3", fmt::format("NumMarkers: expected a whole number 0..100000, got '{}'", values[k]));
      }
      markers = static_cast<std::size_t>(n);
    }
  }
  TrajectorySet set;
  const auto names = SplitTabs(lines[3]);
  for (std::size_t k = 2; k < names.size(); ++k) {
    if (!names[k].empty()) set.trajectories.push_back({names[k], {}});
  }
  if (set.trajectories.size() != markers) {
    throw processing::InputError(source, "line 4", fmt::format("{} marker names for NumMarkers {}", set.trajectories.size(), markers));
  }
  for (std::size_t l = 5; l < lines.size(); ++l) {
    const auto fields = SplitTabs(lines[l]);
    if (fields.empty() || (fields.size() == 1 && fields[0].empty())) continue;
    const int line = static_cast<int>(l + 1);
    if (fields.size() < 2 + 3 * markers) {
      throw processing::InputError(source, fmt::format("line {}", line),
                                   fmt::format("expected {} fields, got {}", 2 + 3 * markers, fields.size()));
    }
    const double t = ParseNumber(fields[1], source, line, "Time");
    // |t| < 2^62 ns (146 years): llround would saturate beyond, and differences of times overflow.
    if (!(std::fabs(t) < 4.6e9)) {
      throw processing::InputError(source, fmt::format("line {}", line), fmt::format("Time {} is out of range", fields[1]));
    }
    set.times.push_back(Duration(static_cast<std::int64_t>(std::llround(t * 1e9))));
    for (std::size_t k = 0; k < markers; ++k) {
      Eigen::Vector3d p;
      for (int a = 0; a < 3; ++a) p[a] = unit_scale * ParseNumber(fields[2 + 3 * k + a], source, line, set.trajectories[k].name);
      set.trajectories[k].points.push_back(p);
    }
  }
  try {
    set.Check();
  } catch (const std::invalid_argument& e) {
    throw processing::InputError(source, "Time", e.what());
  }
  return set;
}

TrajectorySet ReadTrcFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw processing::InputError(path, "", "cannot open the file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return ParseTrc(buffer.str(), path);
}

std::vector<AxisComparison> Compare(const TrajectorySet& ours, const TrajectorySet& reference) {
  ours.Check();
  reference.Check();
  std::vector<AxisComparison> out;
  for (const auto& ref : reference.trajectories) {
    const auto it = std::find_if(ours.trajectories.begin(), ours.trajectories.end(),
                                 [&](const Trajectory& t) { return t.name == ref.name; });
    if (it == ours.trajectories.end()) throw std::invalid_argument("Compare: no trajectory named " + ref.name);
    AxisComparison c;
    c.name = ref.name;
    double sum3 = 0;
    std::array<double, 3> sum{}, sum_signed{};
    for (std::size_t i = 0; i < reference.times.size(); ++i) {
      const Duration t = reference.times[i];
      const auto upper = std::lower_bound(ours.times.begin(), ours.times.end(), t);
      if (upper == ours.times.end()) continue;
      const std::size_t b = static_cast<std::size_t>(upper - ours.times.begin());
      Eigen::Vector3d p;
      if (*upper == t) {
        p = it->points[b];
      } else {
        if (b == 0) continue;
        const double f = static_cast<double>((t - ours.times[b - 1]).count()) /
                         static_cast<double>((ours.times[b] - ours.times[b - 1]).count());
        p = (1 - f) * it->points[b - 1] + f * it->points[b];
      }
      const Eigen::Vector3d d = p - ref.points[i];
      for (int a = 0; a < 3; ++a) {
        sum[a] += d[a] * d[a];
        sum_signed[a] += d[a];
        c.max_abs[a] = std::max(c.max_abs[a], std::abs(d[a]));
      }
      sum3 += d.squaredNorm();
      ++c.samples;
    }
    if (c.samples > 0) {
      for (int a = 0; a < 3; ++a) {
        c.rmsd[a] = std::sqrt(sum[a] / c.samples);
        c.mean[a] = sum_signed[a] / c.samples;
        c.sd[a] = std::sqrt(std::max(0.0, c.rmsd[a] * c.rmsd[a] - c.mean[a] * c.mean[a]));
      }
      c.rmsd_3d = std::sqrt(sum3 / c.samples);
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace swimcap::kinematics

#include "capture/sim/sim_clock.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace swimcap::sim {

namespace {

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}
double Unit(std::uint64_t seed, std::uint64_t salt, std::int64_t k) {
  return static_cast<double>(Mix(Mix(seed ^ salt) ^ static_cast<std::uint64_t>(k)) >> 11) * (1.0 / 9007199254740992.0);
}

Result<std::int64_t> ParseInt(const std::string& key, const std::string& value) {
  try {
    std::size_t used = 0;
    const long long v = std::stoll(value, &used);
    if (used != value.size()) throw std::invalid_argument(value);
    return static_cast<std::int64_t>(v);
  } catch (const std::exception&) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option '{}': '{}' is not an integer", key, value);
  }
}
Result<double> ParseDouble(const std::string& key, const std::string& value) {
  try {
    std::size_t used = 0;
    const double v = std::stod(value, &used);
    if (used != value.size() || !std::isfinite(v)) throw std::invalid_argument(value);
    return v;
  } catch (const std::exception&) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option '{}': '{}' is not a number", key, value);
  }
}

}  // namespace

const std::vector<std::string>& ClockFaults::OptionKeys() {
  static const std::vector<std::string> keys{
      "clock_offset_ns", "drift_ppm", "phase_ns", "latency_ns", "jitter_ns", "drop_frames", "drop_rate",
      "stall_at_frame", "stall_ns", "disconnect_at_frame", "host_offset_ns", "host_drift_ppm", "seed"};
  return keys;
}

Result<ClockFaults> ClockFaults::FromOptions(const capture::DeviceOptions& options) {
  ClockFaults f;
  auto get = [&](const char* key) -> const std::string* {
    auto it = options.find(key);
    return it == options.end() ? nullptr : &it->second;
  };
  if (auto* v = get("clock_offset_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("clock_offset_ns", *v)); f.device_offset = Duration(n); }
  if (auto* v = get("drift_ppm")) { SWIMCAP_ASSIGN_OR_RETURN(f.drift_ppm, ParseDouble("drift_ppm", *v)); }
  if (auto* v = get("phase_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("phase_ns", *v)); f.start_phase = Duration(n); }
  if (auto* v = get("latency_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("latency_ns", *v)); f.latency = Duration(n); }
  if (auto* v = get("jitter_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("jitter_ns", *v)); f.jitter = Duration(n); }
  if (auto* v = get("drop_frames")) {
    std::stringstream ss(*v);
    std::string item;
    while (std::getline(ss, item, ',')) {
      if (item.empty()) continue;
      SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("drop_frames", item));
      f.drop_frames.push_back(n);
    }
    std::sort(f.drop_frames.begin(), f.drop_frames.end());
  }
  if (auto* v = get("drop_rate")) { SWIMCAP_ASSIGN_OR_RETURN(f.drop_rate, ParseDouble("drop_rate", *v)); }
  if (auto* v = get("stall_at_frame")) { SWIMCAP_ASSIGN_OR_RETURN(f.stall_at_frame, ParseInt("stall_at_frame", *v)); }
  if (auto* v = get("stall_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("stall_ns", *v)); f.stall_duration = Duration(n); }
  if (auto* v = get("disconnect_at_frame")) { SWIMCAP_ASSIGN_OR_RETURN(f.disconnect_at_frame, ParseInt("disconnect_at_frame", *v)); }
  if (auto* v = get("host_offset_ns")) { SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("host_offset_ns", *v)); f.host_offset = Duration(n); }
  if (auto* v = get("host_drift_ppm")) { SWIMCAP_ASSIGN_OR_RETURN(f.host_drift_ppm, ParseDouble("host_drift_ppm", *v)); }
  if (auto* v = get("seed")) {
    SWIMCAP_ASSIGN_OR_RETURN(auto n, ParseInt("seed", *v));
    f.seed = static_cast<std::uint64_t>(n);
  }
  return f;
}

Status ClockFaults::Check(Duration period) const {
  if (period <= Duration(0)) return MakeError(ErrorCode::kInvalidArgument, "sim clock: period must be positive");
  if (std::abs(drift_ppm) > 10000 || std::abs(host_drift_ppm) > 10000) {
    return MakeError(ErrorCode::kInvalidArgument, "sim clock: drift_ppm/host_drift_ppm beyond +-10000 ppm");
  }
  if (start_phase < Duration(0) || start_phase >= period) {
    return MakeError(ErrorCode::kInvalidArgument, "sim clock: phase_ns {} outside [0, period {})", start_phase.count(),
                     period.count());
  }
  if (latency < Duration(0) || jitter < Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument, "sim clock: latency_ns and jitter_ns must be >= 0");
  }
  if (!(drop_rate >= 0 && drop_rate < 1)) {
    return MakeError(ErrorCode::kInvalidArgument, "sim clock: drop_rate {} outside [0, 1)", drop_rate);
  }
  if (stall_duration < Duration(0)) return MakeError(ErrorCode::kInvalidArgument, "sim clock: stall_ns must be >= 0");
  for (auto k : drop_frames) {
    if (k < 0) return MakeError(ErrorCode::kInvalidArgument, "sim clock: drop_frames index {} is negative", k);
  }
  return OkStatus();
}

nlohmann::json ClockFaults::ToJson() const {
  return nlohmann::json{{"clock_offset_ns", device_offset.count()},
                        {"drift_ppm", drift_ppm},
                        {"phase_ns", start_phase.count()},
                        {"latency_ns", latency.count()},
                        {"jitter_ns", jitter.count()},
                        {"drop_frames", drop_frames},
                        {"drop_rate", drop_rate},
                        {"stall_at_frame", stall_at_frame},
                        {"stall_ns", stall_duration.count()},
                        {"disconnect_at_frame", disconnect_at_frame},
                        {"host_offset_ns", host_offset.count()},
                        {"host_drift_ppm", host_drift_ppm},
                        {"seed", seed}};
}

SimClock::SimClock(MonotonicTime epoch, Duration period, ClockFaults faults)
    : epoch_(epoch), period_(period), faults_(std::move(faults)) {}

MonotonicTime SimClock::TrueCapture(std::int64_t k) const {
  // Exact integer nominal part; the drift part in double is below 1 ns for days of frames.
  const std::int64_t nominal = k * period_.count();
  const auto drift = static_cast<std::int64_t>(std::llround(static_cast<double>(nominal) * faults_.drift_ppm * 1e-6));
  return epoch_ + faults_.start_phase + Duration(nominal + drift);
}

DeviceTime SimClock::DeviceTimestamp(std::int64_t k) const {
  return DeviceTime::FromNs(faults_.device_offset.count() + faults_.start_phase.count() + k * period_.count());
}

MonotonicTime SimClock::TrueDelivery(std::int64_t k) const {
  const double u = Unit(faults_.seed, 0x6a17, k);
  const auto jitter = Duration(static_cast<std::int64_t>(u * static_cast<double>(faults_.jitter.count())));
  return TrueCapture(k) + period_ + faults_.latency + jitter;
}

MonotonicTime SimClock::Perceived(MonotonicTime true_time) const {
  const double since = static_cast<double>((true_time - epoch_).count());
  return true_time + faults_.host_offset + Duration(std::llround(since * faults_.host_drift_ppm * 1e-6));
}

bool SimClock::InStall(std::int64_t k) const {
  if (faults_.stall_at_frame < 0 || k < faults_.stall_at_frame) return false;
  return TrueCapture(k) - TrueCapture(faults_.stall_at_frame) < faults_.stall_duration;
}

bool SimClock::Lost(std::int64_t k) const {
  if (std::binary_search(faults_.drop_frames.begin(), faults_.drop_frames.end(), k)) return true;
  if (faults_.drop_rate > 0 && Unit(faults_.seed, 0xd809, k) < faults_.drop_rate) return true;
  return InStall(k);
}

std::int64_t SimClock::FirstFrameAtOrAfter(MonotonicTime t) const {
  if (t <= TrueCapture(0)) return 0;
  const double true_period = static_cast<double>(period_.count()) * (1 + faults_.drift_ppm * 1e-6);
  auto k = static_cast<std::int64_t>(static_cast<double>((t - TrueCapture(0)).count()) / true_period);
  while (k > 0 && TrueCapture(k - 1) >= t) --k;
  while (TrueCapture(k) < t) ++k;
  return k;
}

}  // namespace swimcap::sim

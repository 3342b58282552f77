// The sim camera's clock model and injectable faults; every fault is ground truth.
//
// Frame k of a sim camera (k counts from the world epoch, k >= 0):
//   true capture instant  t_k = epoch + start_phase + k * period * (1 + drift_ppm * 1e-6)
//                         (host CLOCK_MONOTONIC: what really happened; first field for
//                         interlaced video, the second field is at t_k + period / 2)
//   scene time            t_k - epoch (what the renderer poses)
//   device timestamp      device_offset + start_phase + k * period  (the camera's own
//                         clock: it believes its period is nominal, hence the drift)
//   delivery              t_k + period + latency + jitter_k  (the frame is complete after
//                         both fields; never earlier than the previous delivery)
//   host timestamp        Perceived(delivery): the node's view of CLOCK_MONOTONIC, off by
//                         host_offset + host_drift_ppm * 1e-6 * (t - epoch). Clock-sync
//                         tests inject this and check the estimator recovers it.
// Faults that lose frames (drops by index or rate, a stall) make gaps in the device
// sequence; a disconnect ends the stream.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/camera.h"
#include "common/result.h"
#include "common/time.h"

namespace swimcap::sim {

struct ClockFaults {
  Duration device_offset{0};      ///< device clock reading at the epoch (device epoch)
  double drift_ppm = 0;           ///< frame clock rate error: positive = frames come late
  Duration start_phase{0};        ///< first frame's offset after the epoch, [0, period)
  Duration latency{Milliseconds(2)};  ///< delivery delay after the frame is complete
  Duration jitter{0};             ///< extra delivery delay, uniform in [0, jitter)
  std::vector<std::int64_t> drop_frames;  ///< frame indices (since the epoch) lost
  double drop_rate = 0;           ///< additional random loss probability per frame
  std::int64_t stall_at_frame = -1;  ///< first frame index of a stall (-1: none)
  Duration stall_duration{0};     ///< frames captured during the stall are lost
  std::int64_t disconnect_at_frame = -1;  ///< the camera vanishes before this frame
  Duration host_offset{0};        ///< node clock perception offset (see header comment)
  double host_drift_ppm = 0;      ///< node clock perception drift
  std::uint64_t seed = 1;         ///< jitter and random drops

  Status Check(Duration period) const;
  nlohmann::json ToJson() const;
  /// Reads the keys DeviceOptions use (see docs/simulator.md "Faults"); unknown keys are
  /// not this function's business (the camera checks them).
  static Result<ClockFaults> FromOptions(const capture::DeviceOptions& options);
  static const std::vector<std::string>& OptionKeys();
};

class SimClock {
 public:
  SimClock(MonotonicTime epoch, Duration period, ClockFaults faults);

  MonotonicTime epoch() const { return epoch_; }
  Duration period() const { return period_; }
  const ClockFaults& faults() const { return faults_; }

  MonotonicTime TrueCapture(std::int64_t k) const;
  Duration SceneTime(std::int64_t k) const { return TrueCapture(k) - epoch_; }
  DeviceTime DeviceTimestamp(std::int64_t k) const;
  /// Delivery instant on the true host clock (jitter included; not yet made monotonic).
  MonotonicTime TrueDelivery(std::int64_t k) const;
  /// The node's perceived CLOCK_MONOTONIC for a true instant.
  MonotonicTime Perceived(MonotonicTime true_time) const;
  /// Lost to a drop or a stall (the device sequence skips it).
  bool Lost(std::int64_t k) const;
  bool InStall(std::int64_t k) const;
  bool Disconnected(std::int64_t k) const {
    return faults_.disconnect_at_frame >= 0 && k >= faults_.disconnect_at_frame;
  }
  /// First frame whose true capture instant is at or after t.
  std::int64_t FirstFrameAtOrAfter(MonotonicTime t) const;

 private:
  MonotonicTime epoch_;
  Duration period_;
  ClockFaults faults_;
};

}  // namespace swimcap::sim

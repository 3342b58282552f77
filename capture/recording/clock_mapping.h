// ClockMapping: how the recorder turns a frame's host time (this node's CLOCK_MONOTONIC)
// into session time. The client's clock sync implements it (ClockSyncMapping over
// swimcap::clock::ClockMapping); standalone recording uses IdentityClockMapping, where the
// session timebase is this host's monotonic clock with zero offset, recorded as such.
//
// Thread safety: ToSession() is called from every camera's writer thread while the sync
// may update the mapping; implementations must be safe for concurrent use.
#pragma once

#include <memory>
#include <mutex>

#include "capture/recording/sidecar/manifest.h"
#include "common/clock/clock_sync.h"
#include "common/time.h"

namespace swimcap::capture::recording {

struct SessionStamp {
  SessionTime time;      ///< invalid if the host time was invalid
  Duration uncertainty;  ///< +- bound on |time - true session time|
};

class ClockMapping {
 public:
  virtual ~ClockMapping() = default;
  virtual SessionStamp ToSession(MonotonicTime host_time) const = 0;
  /// The inverse, for turning a scheduled session time (T0/T1) into a local deadline.
  virtual MonotonicTime ToLocal(SessionTime session_time) const = 0;
  /// What goes into manifest.json "clock".
  virtual ManifestClock Describe() const = 0;
};

/// session = monotonic, uncertainty 0: the standalone recorder's mapping.
class IdentityClockMapping final : public ClockMapping {
 public:
  SessionStamp ToSession(MonotonicTime host_time) const override;
  MonotonicTime ToLocal(SessionTime session_time) const override;
  ManifestClock Describe() const override;
};

/// Wraps the clock-sync estimator's current mapping; Update() from the sync thread.
class ClockSyncMapping final : public ClockMapping {
 public:
  explicit ClockSyncMapping(clock::ClockMapping initial, std::string samples_file = "");
  void Update(const clock::ClockMapping& mapping);
  SessionStamp ToSession(MonotonicTime host_time) const override;
  MonotonicTime ToLocal(SessionTime session_time) const override;
  ManifestClock Describe() const override;

 private:
  mutable std::mutex mutex_;
  clock::ClockMapping mapping_;
  std::string samples_file_;
};

}  // namespace swimcap::capture::recording

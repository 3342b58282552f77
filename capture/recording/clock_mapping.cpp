#include "capture/recording/clock_mapping.h"

namespace swimcap::capture::recording {

SessionStamp IdentityClockMapping::ToSession(MonotonicTime host_time) const {
  if (!host_time.valid()) return {SessionTime::Invalid(), Duration(0)};
  return {SessionTime::FromNs(host_time.ns()), Duration(0)};
}

MonotonicTime IdentityClockMapping::ToLocal(SessionTime session_time) const {
  return session_time.valid() ? MonotonicTime::FromNs(session_time.ns()) : MonotonicTime::Invalid();
}

ManifestClock IdentityClockMapping::Describe() const {
  return ManifestClock{"identity", "host-monotonic", 0, 0, ""};
}

ClockSyncMapping::ClockSyncMapping(clock::ClockMapping initial, std::string samples_file)
    : mapping_(initial), samples_file_(std::move(samples_file)) {}

void ClockSyncMapping::Update(const clock::ClockMapping& mapping) {
  std::lock_guard lock(mutex_);
  mapping_ = mapping;
}

SessionStamp ClockSyncMapping::ToSession(MonotonicTime host_time) const {
  if (!host_time.valid()) return {SessionTime::Invalid(), Duration(0)};
  std::lock_guard lock(mutex_);
  return {mapping_.ToSession(host_time), mapping_.UncertaintyAt(host_time)};
}

MonotonicTime ClockSyncMapping::ToLocal(SessionTime session_time) const {
  if (!session_time.valid()) return MonotonicTime::Invalid();
  std::lock_guard lock(mutex_);
  return mapping_.ToLocal(session_time);
}

ManifestClock ClockSyncMapping::Describe() const {
  std::lock_guard lock(mutex_);
  const MonotonicTime ref = mapping_.reference.valid() ? mapping_.reference : NowMonotonic();
  return ManifestClock{"clock-sync", "server-monotonic", (mapping_.ToSession(ref) - SessionTime::FromNs(ref.ns())).count(),
                       mapping_.uncertainty.count(), samples_file_};
}

}  // namespace swimcap::capture::recording

#include "capture/backends/support/sequence_tracker.h"

#include <algorithm>
#include <limits>

namespace swimcap::capture::backends {

std::uint64_t SequenceTracker::ForwardDistance(std::uint64_t from, std::uint64_t to,
                                               std::uint64_t modulus) {
  if (modulus == 0) return to - from;  // unsigned wrap is the 2^64 modulus
  return (to % modulus + modulus - from % modulus) % modulus;
}

SequenceTracker::Step SequenceTracker::Next(std::uint64_t raw) {
  Step step;
  const bool in_range =
      raw >= first_value_ && (modulus_ == 0 || raw - first_value_ < modulus_);
  const std::uint64_t value = raw - first_value_;
  if (!started_) {
    started_ = true;
    last_raw_ = in_range ? value : 0;
    last_sequence_ = 0;
    step.discontinuity = !in_range;
    return step;
  }
  if (!in_range) {
    off_track_run_ = 0;
    step.discontinuity = true;
    step.sequence = last_sequence_;
    return step;
  }
  const std::uint64_t distance = ForwardDistance(last_raw_, value, modulus_);
  const std::uint64_t half =
      modulus_ == 0 ? (std::uint64_t{1} << 63) : modulus_ / 2;
  if (distance == 0) {
    off_track_run_ = 0;
    step.duplicate = true;
    step.sequence = last_sequence_;
    return step;
  }
  if (distance > half) {
    step.discontinuity = true;
    const bool follows = off_track_run_ > 0 &&
                         ForwardDistance(off_track_last_, value, modulus_) == 1;
    off_track_run_ = follows ? off_track_run_ + 1 : 1;
    off_track_last_ = value;
    if (off_track_run_ >= kReanchorAfter) {
      off_track_run_ = 0;
      last_raw_ = value;
      step.sequence = ++last_sequence_;
      return step;
    }
    step.sequence = last_sequence_;
    return step;
  }
  off_track_run_ = 0;
  last_raw_ = value;
  const std::uint64_t dropped = distance - 1;
  total_dropped_ += dropped;
  last_sequence_ += distance;
  step.sequence = last_sequence_;
  step.dropped_before = static_cast<std::uint32_t>(
      std::min<std::uint64_t>(dropped, std::numeric_limits<std::uint32_t>::max()));
  return step;
}

}  // namespace swimcap::capture::backends

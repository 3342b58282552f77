// Wrap-safe normalization of a device's frame counter (STYLE.md habit 3: gaps are visible).
//
// Devices count frames in a small register that wraps: V4L2 `sequence` is 32 bits, GigE
// Vision 1.x block ids are 16 bits and skip 0 (1..65535), GigE Vision 2 extended ids are
// 64 bits. The tracker turns that into a 64-bit sequence starting at 0 with the number of
// frames missing before each one, using forward differences modulo the counter range (the
// same idea as libcamera's V4L2VideoDevice firstFrame_ bookkeeping and Aravis'
// arvgvstream.c missing-frame accounting).
#pragma once

#include <cstdint>

namespace swimcap::capture::backends {

class SequenceTracker {
 public:
  /// Raw counter values are first_value .. first_value + modulus - 1; modulus 0 means a
  /// 64-bit counter that does not wrap in practice.
  /// V4L2: (1ull << 32, 0). GigE Vision 1.x: (65535, 1). GigE Vision 2 extended ids: (0, 0).
  explicit SequenceTracker(std::uint64_t modulus, std::uint64_t first_value = 0)
      : modulus_(modulus), first_value_(first_value) {}

  struct Step {
    std::uint64_t sequence = 0;       ///< normalized: 0 for the first frame seen
    std::uint32_t dropped_before = 0; ///< frames missing between the previous one and this
    bool duplicate = false;           ///< same raw value as the previous frame
    /// Raw value went backwards (more than half the range ahead) or is outside the range:
    /// a stale, reordered or corrupt id. The frame gets the previous sequence (callers flag
    /// it duplicate/damaged) and the history is kept, so the next good id counts right.
    /// Only kReanchorAfter consecutive ids in a row on a new track mean the device really
    /// restarted its counter: the tracker then follows it (sequence = previous + 1).
    bool discontinuity = false;
  };

  Step Next(std::uint64_t raw);

  /// Forget history: the next frame becomes sequence 0 again (a new stream).
  void Reset() { started_ = false; total_dropped_ = 0; }

  bool started() const { return started_; }
  std::uint64_t total_dropped() const { return total_dropped_; }

  /// Forward distance from `from` to `to` on a counter of `modulus` values (0 = 2^64).
  static constexpr int kReanchorAfter = 3;

  static std::uint64_t ForwardDistance(std::uint64_t from, std::uint64_t to,
                                       std::uint64_t modulus);

 private:
  std::uint64_t modulus_;
  std::uint64_t first_value_;
  bool started_ = false;
  std::uint64_t last_raw_ = 0;      // normalized to 0-based
  std::uint64_t last_sequence_ = 0;
  std::uint64_t total_dropped_ = 0;
  int off_track_run_ = 0;            // consecutive ids following each other off the track
  std::uint64_t off_track_last_ = 0;
};

}  // namespace swimcap::capture::backends

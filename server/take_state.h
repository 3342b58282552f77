// The take state machine of the server (DESIGN.md "Server"; STYLE.md habit 7):
//
//   Idle --Arm(name)--> Armed --Start(T0)--> Recording --Stop(T1)--> Stopping --Finish()--> Idle
//   Armed/Recording/Stopping --Abort()--> Idle
//
// Every command checks the state first and fails with ErrorCode::kState naming the state
// ("cannot start: no take is armed (state idle)"). The machine is pure bookkeeping: it
// assigns take numbers and output folders; sending commands to nodes is the daemon's job.
// Not thread-safe: the server's io thread owns it.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::server {

enum class TakeState : std::uint8_t { kIdle, kArmed, kRecording, kStopping };
const char* TakeStateName(TakeState state);

/// How a take ended (session log and manifest).
enum class TakeOutcome : std::uint8_t { kNone, kStopped, kAborted };
const char* TakeOutcomeName(TakeOutcome outcome);

struct TakeInfo {
  std::uint32_t number = 0;  ///< 1, 2, ... within the session
  std::string id;            ///< zero-padded number, "001"
  std::string name;          ///< operator's name, [A-Za-z0-9._-]{1,64}
  /// Relative take folder: "<session>/<NNN>_<name>"; each node writes
  /// "<output_dir>/<node>/<camera>.*" below its output root.
  std::string output_dir;
  bool immediate = false;    ///< started in "immediate" (old, unscheduled) mode
  SessionTime t0;            ///< scheduled start (invalid until started)
  SessionTime t1;            ///< scheduled stop (invalid until stopped)
  TakeOutcome outcome = TakeOutcome::kNone;
  /// Frames each node reported on disk for this take (its STOP/ABORT ack), by node id.
  std::map<std::string, std::uint64_t> frames_written;
};

/// Take and session names: 1..64 characters of [A-Za-z0-9._-], not "." or "..".
Status ValidateTakeName(std::string_view name, std::string_view what = "take name");

class TakeStateMachine {
 public:
  /// `first_number` lets a restarted server continue a session's numbering.
  explicit TakeStateMachine(std::string session_name, std::uint32_t first_number = 1);

  TakeState state() const { return state_; }
  const std::string& session_name() const { return session_name_; }
  /// The armed/recording/stopping take; nullopt when idle.
  const std::optional<TakeInfo>& current() const { return current_; }
  /// Takes that ended (stopped or aborted), oldest first.
  const std::vector<TakeInfo>& finished() const { return finished_; }
  std::uint32_t next_number() const { return next_number_; }

  /// Idle -> Armed: assigns the next number and the output folder.
  Result<TakeInfo> Arm(std::string_view name);
  /// Armed -> Recording with the scheduled (or, immediate, the send-time) T0.
  Status Start(SessionTime t0, bool immediate);
  /// Recording -> Stopping. T1 must be after T0.
  Status Stop(SessionTime t1);
  /// Records what `node` reported on disk for take `take_id` (its STOP/ABORT ack), the
  /// current take or a finished one (an ack after the stop timeout). kNotFound otherwise.
  Status NoteFramesWritten(std::string_view take_id, const std::string& node, std::uint64_t frames);
  /// Stopping -> Idle: the stop went through (all acks in, or the ack deadline passed).
  Result<TakeInfo> Finish();
  /// Armed/Recording/Stopping -> Idle, outcome aborted.
  Result<TakeInfo> Abort();

  /// A restarted server continues where the last one was (its saved session state): the
  /// next take number (never lower than now) and, if a take was active, that take in its
  /// state (armed: no T0; recording: T0; stopping: T0 < T1). Only when idle; the take must
  /// fit the state and the session (kInvalidArgument names what does not).
  Status Restore(std::uint32_t next_number, const std::optional<TakeInfo>& take, TakeState state);

 private:
  Error StateError(std::string_view command, std::string_view need) const;
  Result<TakeInfo> End(TakeOutcome outcome);

  std::string session_name_;
  std::uint32_t next_number_;
  TakeState state_ = TakeState::kIdle;
  std::optional<TakeInfo> current_;
  std::vector<TakeInfo> finished_;
};

}  // namespace swimcap::server

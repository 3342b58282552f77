#include "server/take_state.h"

#include <algorithm>

#include <fmt/format.h>

namespace swimcap::server {

const char* TakeStateName(TakeState state) {
  switch (state) {
    case TakeState::kIdle: return "idle";
    case TakeState::kArmed: return "armed";
    case TakeState::kRecording: return "recording";
    case TakeState::kStopping: return "stopping";
  }
  return "unknown";
}

const char* TakeOutcomeName(TakeOutcome outcome) {
  switch (outcome) {
    case TakeOutcome::kNone: return "none";
    case TakeOutcome::kStopped: return "stopped";
    case TakeOutcome::kAborted: return "aborted";
  }
  return "unknown";
}

Status ValidateTakeName(std::string_view name, std::string_view what) {
  if (name.empty() || name.size() > 64) {
    return MakeError(ErrorCode::kInvalidArgument, "{} must be 1..64 characters (got {})", what,
                     name.size());
  }
  if (name == "." || name == "..") {
    return MakeError(ErrorCode::kInvalidArgument, "{} '{}' is not allowed", what, name);
  }
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{} '{}': character '{}' not allowed (use A-Z a-z 0-9 . _ -)", what, name,
                       c);
    }
  }
  return OkStatus();
}

TakeStateMachine::TakeStateMachine(std::string session_name, std::uint32_t first_number)
    : session_name_(std::move(session_name)), next_number_(first_number == 0 ? 1 : first_number) {}

Error TakeStateMachine::StateError(std::string_view command, std::string_view need) const {
  return MakeError(ErrorCode::kState, "cannot {}: {} (state {})", command, need,
                   TakeStateName(state_));
}

Result<TakeInfo> TakeStateMachine::Arm(std::string_view name) {
  if (state_ != TakeState::kIdle) {
    return StateError("arm", fmt::format("take {} is still {}", current_->id,
                                         TakeStateName(state_)));
  }
  SWIMCAP_RETURN_IF_ERROR(ValidateTakeName(name));
  if (next_number_ > 999999) {
    return MakeError(ErrorCode::kResourceExhausted, "session '{}' has no take numbers left",
                     session_name_);
  }
  TakeInfo take;
  take.number = next_number_++;
  take.id = fmt::format("{:03d}", take.number);
  take.name = std::string(name);
  take.output_dir = fmt::format("{}/{}_{}", session_name_, take.id, take.name);
  current_ = take;
  state_ = TakeState::kArmed;
  return take;
}

Status TakeStateMachine::Start(SessionTime t0, bool immediate) {
  if (state_ != TakeState::kArmed) return StateError("start", "no take is armed");
  if (!t0.valid()) return MakeError(ErrorCode::kInvalidArgument, "start: T0 is not a valid time");
  current_->t0 = t0;
  current_->immediate = immediate;
  state_ = TakeState::kRecording;
  return OkStatus();
}

Status TakeStateMachine::Stop(SessionTime t1) {
  if (state_ != TakeState::kRecording) return StateError("stop", "no take is recording");
  if (!t1.valid() || t1 <= current_->t0) {
    return MakeError(ErrorCode::kInvalidArgument, "stop: T1 ({} ns) must be after T0 ({} ns)",
                     t1.ns(), current_->t0.ns());
  }
  current_->t1 = t1;
  state_ = TakeState::kStopping;
  return OkStatus();
}

Status TakeStateMachine::NoteFramesWritten(std::string_view take_id, const std::string& node,
                                           std::uint64_t frames) {
  if (current_ && current_->id == take_id) {
    current_->frames_written[node] = frames;
    return OkStatus();
  }
  for (auto it = finished_.rbegin(); it != finished_.rend(); ++it) {
    if (it->id == take_id) {
      it->frames_written[node] = frames;
      return OkStatus();
    }
  }
  return MakeError(ErrorCode::kNotFound, "no take '{}' in session {}", take_id, session_name_);
}

Result<TakeInfo> TakeStateMachine::Finish() {
  if (state_ != TakeState::kStopping) return StateError("finish", "no take is stopping");
  return End(TakeOutcome::kStopped);
}

Result<TakeInfo> TakeStateMachine::Abort() {
  if (state_ == TakeState::kIdle) return StateError("abort", "no take is active");
  return End(TakeOutcome::kAborted);
}

Status TakeStateMachine::Restore(std::uint32_t next_number, const std::optional<TakeInfo>& take,
                                 TakeState state) {
  if (state_ != TakeState::kIdle) return StateError("restore", "the state machine is idle");
  if (take.has_value() != (state != TakeState::kIdle)) {
    return MakeError(ErrorCode::kInvalidArgument, "restore: a take goes with armed/recording/stopping, none with idle");
  }
  if (take) {
    SWIMCAP_RETURN_IF_ERROR(ValidateTakeName(take->name));
    if (take->number == 0 || take->id != fmt::format("{:03}", take->number) ||
        take->output_dir != fmt::format("{}/{}_{}", session_name_, take->id, take->name)) {
      return MakeError(ErrorCode::kInvalidArgument, "restore: take {} '{}' ({}) is not a take of session {}",
                       take->number, take->name, take->output_dir, session_name_);
    }
    const bool t0 = take->t0.valid(), t1 = take->t1.valid();
    const bool fits = (state == TakeState::kArmed && !t0 && !t1) || (state == TakeState::kRecording && t0 && !t1) ||
                      (state == TakeState::kStopping && t0 && t1 && take->t1 > take->t0);
    if (!fits) return MakeError(ErrorCode::kInvalidArgument, "restore: take {} has T0/T1 that do not fit state {}",
                                take->id, TakeStateName(state));
    if (next_number <= take->number) next_number = take->number + 1;
  }
  next_number_ = std::max(next_number_, next_number);
  current_ = take;
  state_ = state;
  return OkStatus();
}

Result<TakeInfo> TakeStateMachine::End(TakeOutcome outcome) {
  TakeInfo take = *current_;
  take.outcome = outcome;
  finished_.push_back(take);
  current_.reset();
  state_ = TakeState::kIdle;
  return take;
}

}  // namespace swimcap::server

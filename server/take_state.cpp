#include "server/take_state.h"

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

Result<TakeInfo> TakeStateMachine::Finish() {
  if (state_ != TakeState::kStopping) return StateError("finish", "no take is stopping");
  return End(TakeOutcome::kStopped);
}

Result<TakeInfo> TakeStateMachine::Abort() {
  if (state_ == TakeState::kIdle) return StateError("abort", "no take is active");
  return End(TakeOutcome::kAborted);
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

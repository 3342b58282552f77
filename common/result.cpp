#include "common/result.h"

namespace swimcap {

const char* ErrorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return "invalid-argument";
    case ErrorCode::kNotFound: return "not-found";
    case ErrorCode::kAlreadyExists: return "already-exists";
    case ErrorCode::kIo: return "io-error";
    case ErrorCode::kNoSpace: return "no-space";
    case ErrorCode::kProtocol: return "protocol-error";
    case ErrorCode::kAuthentication: return "authentication-failed";
    case ErrorCode::kState: return "wrong-state";
    case ErrorCode::kTimeout: return "timeout";
    case ErrorCode::kUnavailable: return "unavailable";
    case ErrorCode::kResourceExhausted: return "resource-exhausted";
    case ErrorCode::kUnsupported: return "unsupported";
    case ErrorCode::kInternal: return "internal-error";
  }
  return "unknown-error";
}

std::string Error::ToString() const { return std::string(ErrorCodeName(code)) + ": " + message; }

}  // namespace swimcap

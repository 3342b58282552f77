// Result<T>: a value or an Error the operator can act on. The error model of the daemons
// and capture layers (STYLE.md habit 8): no exceptions cross module boundaries there.
// Processing stages throw instead (with file and field named), and may call
// .ValueOrThrow() at their boundary.
//
//   Result<Config> LoadConfig(const std::string& path);
//   auto cfg = LoadConfig(path);
//   if (!cfg) { log->error("{}", cfg.error().message); return; }
//   Use(*cfg);
#pragma once

#include <cassert>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

#include <fmt/format.h>

namespace swimcap {

/// Broad category of a failure; the message says the specifics.
enum class ErrorCode {
  kInvalidArgument,   ///< bad input: config value, CLI flag, malformed file or message
  kNotFound,          ///< file, device, camera, node or take that does not exist
  kAlreadyExists,     ///< take folder or id already used
  kIo,                ///< read/write/sync failure of a file or device
  kNoSpace,           ///< disk full or below the low-space threshold
  kProtocol,          ///< peer sent something the protocol forbids (or wrong version)
  kAuthentication,    ///< bad HMAC, bad token, unknown key id
  kState,             ///< command not allowed in the current state
  kTimeout,           ///< deadline passed
  kUnavailable,       ///< device disconnected, peer unreachable; may succeed later
  kResourceExhausted, ///< queue full, buffer pool empty, too large
  kUnsupported,       ///< format/feature not offered by this device or build
  kInternal,          ///< a bug: an invariant did not hold
};

const char* ErrorCodeName(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;

  /// "invalid-argument: node.toml:12: key 'camera.fps' ..."
  std::string ToString() const;

  /// Prefixes context: Error{..., "x"}.Context("opening take") -> "opening take: x".
  Error Context(const std::string& what) const& { return Error{code, what + ": " + message}; }
  Error Context(const std::string& what) && {
    message = what + ": " + message;
    return std::move(*this);
  }
};

template <typename... Args>
Error MakeError(ErrorCode code, fmt::format_string<Args...> format, Args&&... args) {
  return Error{code, fmt::format(format, std::forward<Args>(args)...)};
}

/// Thrown only by ValueOrThrow() (processing boundary).
class ErrorException : public std::runtime_error {
 public:
  explicit ErrorException(Error error)
      : std::runtime_error(error.ToString()), error_(std::move(error)) {}
  const Error& error() const { return error_; }

 private:
  Error error_;
};

template <typename T>
class [[nodiscard]] Result {
  static_assert(!std::is_same_v<T, Error>, "Result<Error> is ambiguous");

 public:
  Result(T value) : v_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit
  Result(Error error) : v_(std::in_place_index<1>, std::move(error)) {}  // NOLINT: implicit

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const { assert(!ok()); return std::get<1>(v_); }

  T ValueOr(T fallback) const& { return ok() ? value() : std::move(fallback); }
  T ValueOrThrow() && {
    if (!ok()) throw ErrorException(std::get<1>(std::move(v_)));
    return std::get<0>(std::move(v_));
  }

 private:
  std::variant<T, Error> v_;
};

/// Result<void>: success or an Error.
template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { assert(!ok_); return error_; }
  void ValueOrThrow() const {
    if (!ok_) throw ErrorException(error_);
  }

 private:
  Error error_;
  bool ok_ = true;
};

using Status = Result<void>;
inline Status OkStatus() { return Status(); }

}  // namespace swimcap

/// Returns the error of a Result/Status expression from the enclosing function.
#define SWIMCAP_RETURN_IF_ERROR(expr)                   \
  do {                                                  \
    if (auto swimcap_status_ = (expr); !swimcap_status_) \
      return swimcap_status_.error();                   \
  } while (false)

#define SWIMCAP_CONCAT_INNER_(a, b) a##b
#define SWIMCAP_CONCAT_(a, b) SWIMCAP_CONCAT_INNER_(a, b)
/// SWIMCAP_ASSIGN_OR_RETURN(auto cfg, LoadConfig(path));
#define SWIMCAP_ASSIGN_OR_RETURN(lhs, expr)                                  \
  auto SWIMCAP_CONCAT_(swimcap_result_, __LINE__) = (expr);                  \
  if (!SWIMCAP_CONCAT_(swimcap_result_, __LINE__))                           \
    return SWIMCAP_CONCAT_(swimcap_result_, __LINE__).error();               \
  lhs = std::move(SWIMCAP_CONCAT_(swimcap_result_, __LINE__)).value()

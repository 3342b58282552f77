// The console's HTTP layer without sockets: request checks (Host, Origin, auth, method,
// size), login sessions, the REST API (/api/...) and the static page (server/web/). The
// network server (console_server.h) feeds parsed requests here; unit tests and the fuzz
// target feed raw bytes through ParseRequest(). docs/console-api.md is the reference.
//
// Checks, in order, for every request:
//   Host must be present and name this server: an IP literal, "localhost", or one of
//   ConsoleOptions::allowed_hosts (a DNS-rebinding page cannot pass) -> else 400/403.
//   State changes only over POST (GET/HEAD on an action -> 405); POST bodies are JSON
//   (Content-Type application/json -> else 415) and, when a browser sends Origin, it must
//   be http(s)://<Host> (-> else 403). The WebSocket upgrade needs that Origin too.
//   /api/* (except /api/login) and /ws need a live session cookie or
//   "Authorization: Bearer <console token>" (-> else 401). Tokens compare in constant time.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include <boost/beast/http.hpp>

#include "common/result.h"
#include "common/time.h"
#include "server/console/console_backend.h"
#include "server/console/console_state.h"

namespace swimcap::console {

namespace http = boost::beast::http;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

struct ConsoleOptions {
  std::string listen = "127.0.0.1:8080";  ///< console.listen, host:port ("0.0.0.0:8080" for a tablet)
  std::string token;                      ///< console.token, >= 16 characters
  std::string web_root;                   ///< folder with index.html, app.js, style.css
  std::vector<std::string> allowed_hosts; ///< extra host names accepted in Host (besides IPs, localhost)
  Duration session_ttl = Seconds(12 * 3600);  ///< a login lasts this long
  std::size_t max_sessions = 64;          ///< oldest login is dropped beyond this
  std::size_t max_header_bytes = 8 * 1024;   ///< larger -> 431
  std::size_t max_body_bytes = 16 * 1024;    ///< larger -> 413
  std::size_t max_ws_message_bytes = 4 * 1024;  ///< larger client frames close the socket (1009)
  std::size_t max_connections = 64;       ///< further connections are closed at once
  Duration request_timeout = Seconds(30); ///< to read one request
  Duration push_period = Milliseconds(500);    ///< WebSocket state push (2 Hz)
  Duration status_period = Milliseconds(500);  ///< polling the daemon
  Duration preview_period = Milliseconds(1000);  ///< per camera thumbnail (1 fps)
  std::uint32_t preview_max_width = 320;
  int max_failed_logins_per_minute = 10;  ///< then 429 until the minute is over
  StateOptions state;

  Status Check() const;
};

/// Parses one HTTP/1.1 request from `bytes` with the option limits. On failure `status`
/// is the HTTP status to answer (400 malformed, 431 headers too large, 413 body too large)
/// and the message says why.
struct ParseFailure {
  http::status status;
  std::string message;
};
struct ParseOutcome {
  bool ok = false;
  Request request;
  ParseFailure failure{http::status::bad_request, ""};
};
ParseOutcome ParseRequest(std::string_view bytes, const ConsoleOptions& options);
/// Maps a Beast parser error to the status above.
http::status StatusForParseError(const boost::system::error_code& ec);

/// A JSON error response {"ok": false, "error": {"code": ..., "message": ...}}.
Response ErrorResponse(http::status status, std::string_view code, std::string_view message,
                       unsigned version = 11, bool keep_alive = false);

/// Logins. Thread-safe.
class SessionStore {
 public:
  SessionStore(Duration ttl, std::size_t max_sessions) : ttl_(ttl), max_(max_sessions) {}
  /// A new random session id (32 hex characters, from OpenSSL's RAND_bytes).
  Result<std::string> Create(MonotonicTime now);
  bool Valid(std::string_view id, MonotonicTime now);
  void Remove(std::string_view id);
  std::size_t size() const;

 private:
  const Duration ttl_;
  const std::size_t max_;
  mutable std::mutex mu_;
  std::map<std::string, MonotonicTime, std::less<>> expiry_;
};

inline constexpr std::string_view kSessionCookie = "swimcap_session";

class ConsoleApi {
 public:
  ConsoleApi(ConsoleOptions options, ConsoleBackend& backend, ConsoleState& state);

  /// Answers one request. May block on the backend (start/stop): call it off the io thread.
  Response Handle(const Request& request);

  /// The checks of a WebSocket upgrade on /ws: returns an error response to send instead,
  /// or nullopt when the upgrade may go ahead. `session` receives the session id (or "" for
  /// bearer auth) so the socket is closed when that login expires.
  std::optional<Response> CheckUpgrade(const Request& request, std::string& session);
  /// Whether a WebSocket's login is still valid (bearer logins never expire).
  bool SessionValid(const std::string& session);

  const ConsoleOptions& options() const { return options_; }
  SessionStore& sessions() { return sessions_; }

 private:
  std::optional<Response> CheckHost(const Request& request) const;
  std::optional<Response> CheckOrigin(const Request& request, bool required) const;
  /// Returns the session id ("" for bearer), or an error response.
  std::optional<Response> Authenticate(const Request& request, std::string& session);
  Response Login(const Request& request);
  Response Logout(const Request& request);
  Response Static(const Request& request, std::string_view target);
  Response Action(const Request& request, std::string_view path);
  Response Preview(const Request& request, std::string_view query);
  Response Json(const Request& request, http::status status, const nlohmann::json& body) const;
  Response FromError(const Request& request, const Error& error) const;

  const ConsoleOptions options_;
  ConsoleBackend& backend_;
  ConsoleState& state_;
  SessionStore sessions_;
  std::mutex login_mu_;
  MonotonicTime login_window_start_;
  int failed_logins_ = 0;
  std::mutex action_mu_;  ///< one take action at a time
};

}  // namespace swimcap::console

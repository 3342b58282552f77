#include "server/console/console_api.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <fstream>
#include <sstream>

#include <openssl/crypto.h>
#include <openssl/rand.h>

#include <boost/asio/buffer.hpp>
#include <boost/beast/websocket/rfc6455.hpp>

#include "common/log.h"

namespace swimcap::console {

using nlohmann::json;
namespace beast = boost::beast;

namespace {

std::string_view SV(boost::beast::string_view s) { return {s.data(), s.size()}; }

bool TokenEquals(std::string_view expected, std::string_view given) {
  return expected.size() == given.size() && !expected.empty() &&
         CRYPTO_memcmp(expected.data(), given.data(), expected.size()) == 0;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Host header -> host name without port; "" when malformed.
std::string HostName(std::string_view host) {
  if (host.empty()) return {};
  if (host.front() == '[') {
    const auto end = host.find(']');
    if (end == std::string_view::npos) return {};
    const auto rest = host.substr(end + 1);
    if (!rest.empty() && rest.front() != ':') return {};
    return std::string(host.substr(0, end + 1));
  }
  const auto colon = host.find(':');
  std::string_view name = host.substr(0, colon);
  if (colon != std::string_view::npos) {
    const auto port = host.substr(colon + 1);
    if (port.empty() || port.size() > 5 ||
        !std::all_of(port.begin(), port.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) {
      return {};
    }
  }
  for (char c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-') return {};
  }
  return Lower(name);
}

bool IsIpv4(std::string_view s) {
  int parts = 0;
  std::size_t i = 0;
  while (i <= s.size()) {
    std::size_t j = i;
    while (j < s.size() && std::isdigit(static_cast<unsigned char>(s[j]))) ++j;
    if (j == i || j - i > 3 || std::stoi(std::string(s.substr(i, j - i))) > 255) return false;
    ++parts;
    if (j == s.size()) break;
    if (s[j] != '.') return false;
    i = j + 1;
  }
  return parts == 4;
}

bool IsIpv6Literal(std::string_view s) {
  if (s.size() < 3 || s.front() != '[' || s.back() != ']') return false;
  return std::all_of(s.begin() + 1, s.end() - 1, [](char c) {
    return std::isxdigit(static_cast<unsigned char>(c)) || c == ':' || c == '.';
  });
}

std::string PercentDecode(std::string_view in, bool& ok) {
  std::string out;
  ok = true;
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (in[i] == '%') {
      if (i + 2 >= in.size() || !std::isxdigit(static_cast<unsigned char>(in[i + 1])) ||
          !std::isxdigit(static_cast<unsigned char>(in[i + 2]))) {
        ok = false;
        return {};
      }
      out.push_back(static_cast<char>(std::stoi(std::string(in.substr(i + 1, 2)), nullptr, 16)));
      i += 2;
    } else if (in[i] == '+') {
      out.push_back(' ');
    } else {
      out.push_back(in[i]);
    }
  }
  return out;
}

std::string CookieValue(std::string_view header, std::string_view name) {
  while (!header.empty()) {
    auto semi = header.find(';');
    std::string_view part = header.substr(0, semi);
    header = semi == std::string_view::npos ? std::string_view() : header.substr(semi + 1);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    const auto eq = part.find('=');
    if (eq != std::string_view::npos && part.substr(0, eq) == name) return std::string(part.substr(eq + 1));
  }
  return {};
}

http::status HttpStatusFor(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return http::status::bad_request;
    case ErrorCode::kNotFound: return http::status::not_found;
    case ErrorCode::kAlreadyExists: return http::status::conflict;
    case ErrorCode::kState: return http::status::conflict;
    case ErrorCode::kAuthentication: return http::status::unauthorized;
    case ErrorCode::kTimeout: return http::status::gateway_timeout;
    case ErrorCode::kUnavailable: return http::status::bad_gateway;
    case ErrorCode::kResourceExhausted: return http::status::too_many_requests;
    default: return http::status::internal_server_error;
  }
}

void SecurityHeaders(Response& res) {
  res.set("X-Content-Type-Options", "nosniff");
  res.set("X-Frame-Options", "DENY");
  res.set("Referrer-Policy", "no-referrer");
  res.set("Content-Security-Policy",
          "default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; frame-ancestors 'none'");
}

}  // namespace

Status ConsoleOptions::Check() const {
  if (token.size() < 16) {
    return MakeError(ErrorCode::kInvalidArgument, "console.token must be at least 16 characters (got {})", token.size());
  }
  if (listen.rfind(':') == std::string::npos) {
    return MakeError(ErrorCode::kInvalidArgument, "console.listen '{}' must be host:port", listen);
  }
  if (web_root.empty()) return MakeError(ErrorCode::kInvalidArgument, "console.web_root is empty");
  if (session_ttl <= Duration(0)) return MakeError(ErrorCode::kInvalidArgument, "console.session_ttl_s must be > 0");
  if (max_header_bytes < 1024 || max_body_bytes < 256 || max_ws_message_bytes < 64) {
    return MakeError(ErrorCode::kInvalidArgument, "console size limits are too small to be useful");
  }
  if (push_period < Milliseconds(50) || status_period < Milliseconds(50) || preview_period < Milliseconds(100)) {
    return MakeError(ErrorCode::kInvalidArgument, "console periods must be >= 50 ms (previews >= 100 ms)");
  }
  return state.Check();
}

http::status StatusForParseError(const boost::system::error_code& ec) {
  if (ec == http::error::header_limit) return http::status::request_header_fields_too_large;
  if (ec == http::error::body_limit) return http::status::payload_too_large;
  return http::status::bad_request;
}

ParseOutcome ParseRequest(std::string_view bytes, const ConsoleOptions& options) {
  ParseOutcome out;
  http::request_parser<http::string_body> parser;
  parser.header_limit(static_cast<std::uint32_t>(options.max_header_bytes));
  parser.body_limit(options.max_body_bytes);
  parser.eager(true);
  boost::system::error_code ec;
  std::size_t used = 0;
  while (used < bytes.size() && !parser.is_done()) {
    const std::size_t n = parser.put(boost::asio::buffer(bytes.data() + used, bytes.size() - used), ec);
    if (ec == http::error::need_more) break;
    if (ec) break;
    if (n == 0) break;
    used += n;
  }
  if (!ec && !parser.is_done()) {
    parser.put_eof(ec);
    if (!ec && !parser.is_done()) ec = http::error::partial_message;
  }
  if (ec && ec != http::error::need_more) {
    out.failure = {StatusForParseError(ec), "malformed request: " + ec.message()};
    return out;
  }
  if (!parser.is_done()) {
    out.failure = {http::status::bad_request, "incomplete request"};
    return out;
  }
  out.ok = true;
  out.request = parser.release();
  return out;
}

Response ErrorResponse(http::status status, std::string_view code, std::string_view message, unsigned version,
                       bool keep_alive) {
  Response res{status, version};
  res.set(http::field::content_type, "application/json");
  res.set(http::field::cache_control, "no-store");
  SecurityHeaders(res);
  res.keep_alive(keep_alive);
  res.body() = json{{"ok", false}, {"error", {{"code", code}, {"message", message}}}}.dump();
  res.prepare_payload();
  return res;
}

// ---- sessions -------------------------------------------------------------------------------

Result<std::string> SessionStore::Create(MonotonicTime now) {
  std::array<unsigned char, 16> raw{};
  if (RAND_bytes(raw.data(), static_cast<int>(raw.size())) != 1) {
    return MakeError(ErrorCode::kInternal, "RAND_bytes failed: no random session id");
  }
  static const char* hex = "0123456789abcdef";
  std::string id;
  for (unsigned char b : raw) {
    id.push_back(hex[b >> 4]);
    id.push_back(hex[b & 15]);
  }
  std::lock_guard lock(mu_);
  for (auto it = expiry_.begin(); it != expiry_.end();) it = it->second <= now ? expiry_.erase(it) : std::next(it);
  while (expiry_.size() >= max_) {
    auto oldest = std::min_element(expiry_.begin(), expiry_.end(),
                                   [](const auto& a, const auto& b) { return a.second < b.second; });
    expiry_.erase(oldest);
  }
  expiry_[id] = now + ttl_;
  return id;
}

bool SessionStore::Valid(std::string_view id, MonotonicTime now) {
  if (id.size() != 32) return false;
  std::lock_guard lock(mu_);
  const auto it = expiry_.find(id);
  if (it == expiry_.end()) return false;
  if (it->second <= now) {
    expiry_.erase(it);
    return false;
  }
  return true;
}

void SessionStore::Remove(std::string_view id) {
  std::lock_guard lock(mu_);
  if (auto it = expiry_.find(id); it != expiry_.end()) expiry_.erase(it);
}

std::size_t SessionStore::size() const {
  std::lock_guard lock(mu_);
  return expiry_.size();
}

// ---- API -----------------------------------------------------------------------------------

ConsoleApi::ConsoleApi(ConsoleOptions options, ConsoleBackend& backend, ConsoleState& state)
    : options_(std::move(options)), backend_(backend), state_(state),
      sessions_(options_.session_ttl, options_.max_sessions) {}

Response ConsoleApi::Json(const Request& req, http::status status, const json& body) const {
  Response res{status, req.version()};
  res.set(http::field::content_type, "application/json");
  res.set(http::field::cache_control, "no-store");
  SecurityHeaders(res);
  res.keep_alive(req.keep_alive());
  res.body() = body.dump();
  res.prepare_payload();
  return res;
}

Response ConsoleApi::FromError(const Request& req, const Error& error) const {
  return ErrorResponse(HttpStatusFor(error.code), ErrorCodeName(error.code), error.message, req.version(),
                       req.keep_alive());
}

std::optional<Response> ConsoleApi::CheckHost(const Request& req) const {
  const auto it = req.find(http::field::host);
  if (it == req.end() || req.count(http::field::host) != 1) {
    return ErrorResponse(http::status::bad_request, "invalid-argument", "exactly one Host header is required", req.version());
  }
  const std::string name = HostName(SV(it->value()));
  if (name.empty()) {
    return ErrorResponse(http::status::bad_request, "invalid-argument", "malformed Host header", req.version());
  }
  if (name == "localhost" || IsIpv4(name) || IsIpv6Literal(name)) return std::nullopt;
  for (const auto& h : options_.allowed_hosts) {
    if (Lower(h) == name) return std::nullopt;
  }
  return ErrorResponse(http::status::forbidden, "authentication",
                       "Host '" + name + "' is not this console (add it to console.allowed_hosts)", req.version());
}

std::optional<Response> ConsoleApi::CheckOrigin(const Request& req, bool required) const {
  const auto it = req.find(http::field::origin);
  if (it == req.end()) {
    if (!required) return std::nullopt;
    return ErrorResponse(http::status::forbidden, "authentication-failed", "Origin header required", req.version());
  }
  const std::string origin = Lower(SV(it->value()));
  const std::string host = Lower(SV(req[http::field::host]));
  if (origin == "http://" + host || origin == "https://" + host) return std::nullopt;
  return ErrorResponse(http::status::forbidden, "authentication",
                       "Origin '" + std::string(SV(it->value())) + "' is not this console", req.version());
}

std::optional<Response> ConsoleApi::Authenticate(const Request& req, std::string& session) {
  session.clear();
  if (const auto auth = req.find(http::field::authorization); auth != req.end()) {
    const std::string_view v = SV(auth->value());
    if (v.size() > 7 && Lower(v.substr(0, 7)) == "bearer " && TokenEquals(options_.token, v.substr(7))) {
      return std::nullopt;
    }
    return ErrorResponse(http::status::unauthorized, "authentication-failed", "bad bearer token", req.version());
  }
  const std::string id = CookieValue(SV(req[http::field::cookie]), kSessionCookie);
  if (!id.empty() && sessions_.Valid(id, NowMonotonic())) {
    session = id;
    return std::nullopt;
  }
  return ErrorResponse(http::status::unauthorized, "authentication",
                       id.empty() ? "not logged in" : "session expired, log in again", req.version());
}

bool ConsoleApi::SessionValid(const std::string& session) {
  return session.empty() || sessions_.Valid(session, NowMonotonic());
}

std::optional<Response> ConsoleApi::CheckUpgrade(const Request& req, std::string& session) {
  if (auto bad = CheckHost(req)) return bad;
  if (req.method() != http::verb::get) {
    return ErrorResponse(http::status::method_not_allowed, "invalid-argument", "WebSocket upgrade must be GET", req.version());
  }
  // Browsers always send Origin on a WebSocket handshake; scripts with a bearer token may not.
  const bool bearer = req.find(http::field::authorization) != req.end();
  if (auto bad = CheckOrigin(req, !bearer)) return bad;
  return Authenticate(req, session);
}

Response ConsoleApi::Login(const Request& req) {
  const MonotonicTime now = NowMonotonic();
  {
    std::lock_guard lock(login_mu_);
    if (!login_window_start_.valid() || now - login_window_start_ > Seconds(60)) {
      login_window_start_ = now;
      failed_logins_ = 0;
    }
    if (failed_logins_ >= options_.max_failed_logins_per_minute) {
      return ErrorResponse(http::status::too_many_requests, "resource-exhausted",
                           "too many failed logins; wait a minute", req.version());
    }
  }
  const json body = json::parse(req.body(), nullptr, false);
  if (body.is_discarded() || !body.is_object() || !body.contains("token") || !body["token"].is_string()) {
    return ErrorResponse(http::status::bad_request, "invalid-argument", "login body must be {\"token\": \"...\"}", req.version());
  }
  if (!TokenEquals(options_.token, body["token"].get<std::string>())) {
    std::lock_guard lock(login_mu_);
    failed_logins_++;
    log::Get("server.console")->warn("console login refused: wrong token");
    return ErrorResponse(http::status::unauthorized, "authentication-failed", "wrong token", req.version());
  }
  auto id = sessions_.Create(now);
  if (!id) return FromError(req, id.error());
  const auto ttl_s = std::chrono::duration_cast<std::chrono::seconds>(options_.session_ttl).count();
  Response res = Json(req, http::status::ok, {{"ok", true}, {"expires_in_s", ttl_s}});
  res.set(http::field::set_cookie, std::string(kSessionCookie) + "=" + *id +
                                       "; Path=/; HttpOnly; SameSite=Strict; Max-Age=" + std::to_string(ttl_s));
  log::Get("server.console")->info("console login ({} sessions)", sessions_.size());
  return res;
}

Response ConsoleApi::Logout(const Request& req) {
  const std::string id = CookieValue(SV(req[http::field::cookie]), kSessionCookie);
  if (!id.empty()) sessions_.Remove(id);
  Response res = Json(req, http::status::ok, {{"ok", true}});
  res.set(http::field::set_cookie, std::string(kSessionCookie) + "=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0");
  return res;
}

Response ConsoleApi::Static(const Request& req, std::string_view target) {
  static const std::map<std::string_view, std::pair<std::string_view, std::string_view>> files = {
      {"/", {"index.html", "text/html; charset=utf-8"}},
      {"/index.html", {"index.html", "text/html; charset=utf-8"}},
      {"/app.js", {"app.js", "text/javascript; charset=utf-8"}},
      {"/style.css", {"style.css", "text/css; charset=utf-8"}},
  };
  const auto it = files.find(target);
  if (it == files.end()) return ErrorResponse(http::status::not_found, "not-found", "no such page", req.version(), req.keep_alive());
  const std::string path = options_.web_root + "/" + std::string(it->second.first);
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return ErrorResponse(http::status::internal_server_error, "io-error", "cannot read " + path, req.version(), req.keep_alive());
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  Response res{http::status::ok, req.version()};
  res.set(http::field::content_type, std::string(it->second.second));
  res.set(http::field::cache_control, "no-cache");
  SecurityHeaders(res);
  res.keep_alive(req.keep_alive());
  res.body() = ss.str();
  res.prepare_payload();
  if (req.method() == http::verb::head) res.body().clear();
  return res;
}

Response ConsoleApi::Preview(const Request& req, std::string_view query) {
  std::string camera;
  while (!query.empty()) {
    const auto amp = query.find('&');
    const std::string_view kv = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (kv.rfind("camera=", 0) == 0) {
      bool ok = false;
      camera = PercentDecode(kv.substr(7), ok);
      if (!ok) return ErrorResponse(http::status::bad_request, "invalid-argument", "bad percent-encoding in camera", req.version());
    }
  }
  if (camera.empty()) return ErrorResponse(http::status::bad_request, "invalid-argument", "query camera=<node>/<camera> required", req.version());
  const auto p = state_.LatestPreview(camera);
  if (!p) return ErrorResponse(http::status::not_found, "not-found", "no thumbnail of camera '" + camera + "' yet", req.version(), req.keep_alive());
  Response res{http::status::ok, req.version()};
  res.set(http::field::content_type, "image/jpeg");
  res.set(http::field::cache_control, "no-store");
  SecurityHeaders(res);
  res.keep_alive(req.keep_alive());
  res.body() = p->jpeg;
  res.prepare_payload();
  return res;
}

Response ConsoleApi::Action(const Request& req, std::string_view path) {
  const auto ctype = Lower(SV(req[http::field::content_type]));
  if (ctype.rfind("application/json", 0) != 0) {
    return ErrorResponse(http::status::unsupported_media_type, "invalid-argument",
                         "POST bodies must be Content-Type: application/json", req.version());
  }
  const json body = req.body().empty() ? json::object() : json::parse(req.body(), nullptr, false);
  if (body.is_discarded() || !body.is_object()) {
    return ErrorResponse(http::status::bad_request, "invalid-argument", "request body is not a JSON object", req.version());
  }
  auto str_field = [&](const char* key, std::string& out) -> bool {
    if (!body.contains(key)) return true;
    if (!body[key].is_string()) return false;
    out = body[key].get<std::string>();
    return true;
  };
  auto console_log = log::Get("server.console");
  if (path == "/api/notes") {
    std::string take, text;
    if (!str_field("take", take) || !str_field("text", text)) {
      return ErrorResponse(http::status::bad_request, "invalid-argument", "fields take and text must be strings", req.version());
    }
    auto note = state_.AddNote(take, text, NowRealtime());
    if (!note) return FromError(req, note.error());
    return Json(req, http::status::ok, {{"ok", true}, {"note", *note}});
  }
  std::lock_guard lock(action_mu_);
  if (path == "/api/take/start") {
    std::string name, reason;
    if (!str_field("name", name) || !str_field("reason", reason) ||
        (body.contains("override") && !body["override"].is_boolean())) {
      return ErrorResponse(http::status::bad_request, "invalid-argument",
                           "fields: name (string), override (bool), reason (string)", req.version());
    }
    const bool force = body.value("override", false);
    if (name.empty()) name = state_.ToJson(NowMonotonic()).value("next_take_name", "take1");
    const auto blockers = state_.StartBlockers(NowMonotonic());
    if (!blockers.empty() && !force) {
      return Json(req, http::status::conflict,
                  {{"ok", false},
                   {"error", {{"code", "wrong-state"}, {"message", "not every expected camera is live: " + blockers.front()}}},
                   {"blockers", blockers}});
    }
    auto reply = backend_.Start(name);
    if (!reply) return FromError(req, reply.error());
    if (!blockers.empty()) {
      console_log->warn("take {} started with override past {} blocker(s): {}", reply->value("take", ""),
                        blockers.size(), blockers.front());
      state_.LogOverride(reply->value("take", ""), blockers, reason, NowRealtime());
    }
    console_log->info("take {} '{}' started from the console", reply->value("take", ""), name);
    json out = *reply;
    out["override"] = !blockers.empty();
    return Json(req, http::status::ok, out);
  }
  if (path == "/api/take/stop" || path == "/api/take/abort") {
    auto reply = path == "/api/take/stop" ? backend_.Stop() : backend_.Abort();
    if (!reply) return FromError(req, reply.error());
    console_log->info("take {} from the console", path == "/api/take/stop" ? "stopped" : "aborted");
    return Json(req, http::status::ok, *reply);
  }
  return ErrorResponse(http::status::not_found, "not-found", "no such action", req.version());
}

Response ConsoleApi::Handle(const Request& req) {
  if (auto bad = CheckHost(req)) return *bad;
  const std::string_view full = SV(req.target());
  const auto q = full.find('?');
  const std::string_view target = full.substr(0, q);
  const std::string_view query = q == std::string_view::npos ? std::string_view() : full.substr(q + 1);
  const bool get = req.method() == http::verb::get || req.method() == http::verb::head;
  const bool post = req.method() == http::verb::post;
  static const std::array<std::string_view, 6> actions = {"/api/login", "/api/logout", "/api/take/start",
                                                          "/api/take/stop", "/api/take/abort", "/api/notes"};
  static const std::array<std::string_view, 3> reads = {"/api/state", "/api/takes", "/api/preview"};
  const bool is_action = std::find(actions.begin(), actions.end(), target) != actions.end();
  const bool is_read = std::find(reads.begin(), reads.end(), target) != reads.end();
  auto not_allowed = [&](std::string_view allow) {
    Response res = ErrorResponse(http::status::method_not_allowed, "invalid-argument",
                                 "method " + std::string(SV(req.method_string())) + " not allowed here (use " +
                                     std::string(allow) + ")", req.version(), req.keep_alive());
    res.set(http::field::allow, std::string(allow));
    return res;
  };
  if (is_action) {
    if (!post) return not_allowed("POST");
    if (auto bad = CheckOrigin(req, false)) return *bad;
    if (target == "/api/login") return Login(req);
    if (target == "/api/logout") return Logout(req);
    std::string session;
    if (auto bad = Authenticate(req, session)) return *bad;
    return Action(req, target);
  }
  if (is_read) {
    if (!get) return not_allowed("GET");
    std::string session;
    if (auto bad = Authenticate(req, session)) return *bad;
    if (target == "/api/preview") return Preview(req, query);
    const json state = state_.ToJson(NowMonotonic());
    if (target == "/api/takes") return Json(req, http::status::ok, {{"ok", true}, {"takes", state["take_log"]}});
    json out = state;
    out["ok"] = true;
    return Json(req, http::status::ok, out);
  }
  if (target == "/ws") {
    return ErrorResponse(http::status::upgrade_required, "invalid-argument", "/ws is a WebSocket endpoint",
                         req.version());
  }
  if (target.rfind("/api/", 0) == 0) {
    return ErrorResponse(http::status::not_found, "not-found", "no such endpoint", req.version(), req.keep_alive());
  }
  if (!get) return not_allowed("GET");
  return Static(req, target);
}

}  // namespace swimcap::console

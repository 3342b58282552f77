// ConsoleApi without sockets: Host/Origin checks, login sessions, methods, sizes, the REST
// actions against a fake backend, and the raw request parser.
#include "server/console/console_api.h"

#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/console/console_test_fakes.h"

namespace swimcap::console {
namespace {

using nlohmann::json;
constexpr const char* kToken = "pool-console-token-123";

class ConsoleApiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    web_ = std::filesystem::temp_directory_path() / ("swimcap-console-web-" + std::to_string(::getpid()));
    std::filesystem::create_directories(web_);
    std::ofstream(web_ / "index.html") << "<!doctype html><title>console</title>";
    std::ofstream(web_ / "app.js") << "console.log(1);";
    std::ofstream(web_ / "style.css") << "body{}";
    options_.token = kToken;
    options_.web_root = web_.string();
    options_.allowed_hosts = {"poolside.local"};
    Make();
  }
  void TearDown() override { std::filesystem::remove_all(web_); }
  void Make() {
    state_ = std::make_unique<ConsoleState>(options_.state);
    api_ = std::make_unique<ConsoleApi>(options_, backend_, *state_);
  }
  void Refresh() {
    state_->UpdateStatus(*backend_.Snapshot(), NowMonotonic());
    state_->UpdateTakes(*backend_.Takes());
  }
  void AllCamerasLive() {
    Refresh();
    for (const auto& c : state_->LiveNodeCameras()) state_->UpdatePreview(*backend_.GetPreview(c, 320), NowMonotonic());
  }

  static Request Req(http::verb verb, std::string target, std::string body = "", std::string host = "127.0.0.1:8080") {
    Request r{verb, target, 11};
    if (!host.empty()) r.set(http::field::host, host);
    if (!body.empty() || verb == http::verb::post) {
      r.set(http::field::content_type, "application/json");
      r.body() = body;
      r.prepare_payload();
    }
    return r;
  }
  std::string Login() {
    auto res = api_->Handle(Req(http::verb::post, "/api/login", json{{"token", kToken}}.dump()));
    EXPECT_EQ(res.result(), http::status::ok) << res.body();
    const std::string cookie(res[http::field::set_cookie]);
    EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
    EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos);
    return cookie.substr(0, cookie.find(';'));
  }
  Request Authed(http::verb verb, std::string target, const std::string& cookie, std::string body = "") {
    Request r = Req(verb, std::move(target), std::move(body));
    r.set(http::field::cookie, "theme=dark; " + cookie);
    return r;
  }
  static json Body(const Response& r) { return json::parse(r.body(), nullptr, false); }

  std::filesystem::path web_;
  ConsoleOptions options_;
  testing::FakeBackend backend_;
  std::unique_ptr<ConsoleState> state_;
  std::unique_ptr<ConsoleApi> api_;
};

TEST_F(ConsoleApiTest, ServesThePageWithoutLoginAndNothingElseFromDisk) {
  auto res = api_->Handle(Req(http::verb::get, "/"));
  EXPECT_EQ(res.result(), http::status::ok);
  EXPECT_EQ(res.body(), "<!doctype html><title>console</title>");
  EXPECT_EQ(res[http::field::content_type], "text/html; charset=utf-8");
  EXPECT_EQ(api_->Handle(Req(http::verb::get, "/app.js"))[http::field::content_type], "text/javascript; charset=utf-8");
  for (const char* t : {"/../../etc/passwd", "/index.html/..", "/%2e%2e/etc/passwd", "/server.toml", "/favicon.ico"}) {
    EXPECT_EQ(api_->Handle(Req(http::verb::get, t)).result(), http::status::not_found) << t;
  }
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/")).result(), http::status::method_not_allowed);
}

TEST_F(ConsoleApiTest, HostMustNameThisServer) {
  EXPECT_EQ(api_->Handle(Req(http::verb::get, "/", "", "")).result(), http::status::bad_request);
  for (const char* bad : {"evil.example", "evil.example:8080", "localhost.evil.example", "127.0.0.1:80:80",
                          "[::1", "a b", "127.0.0.1:99999x"}) {
    const auto res = api_->Handle(Req(http::verb::get, "/", "", bad));
    EXPECT_TRUE(res.result() == http::status::forbidden || res.result() == http::status::bad_request) << bad;
  }
  for (const char* good : {"localhost:8080", "127.0.0.1", "10.77.0.1:8080", "[::1]:8080", "POOLSIDE.local:80"}) {
    EXPECT_EQ(api_->Handle(Req(http::verb::get, "/", "", good)).result(), http::status::ok) << good;
  }
  auto twice = Req(http::verb::get, "/");
  twice.insert(http::field::host, "evil.example");
  EXPECT_EQ(api_->Handle(twice).result(), http::status::bad_request);
}

TEST_F(ConsoleApiTest, LoginGivesAnExpiringSessionCookie) {
  EXPECT_EQ(api_->Handle(Req(http::verb::get, "/api/state")).result(), http::status::unauthorized);
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", R"({"token":"wrong-token-wrong-token"})")).result(),
            http::status::unauthorized);
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", R"({"token":"pool-console-token-12"})")).result(),
            http::status::unauthorized);  // a prefix is not the token
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", R"({"tok)")).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", R"({"token":5})")).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Req(http::verb::get, "/api/login")).result(), http::status::method_not_allowed);

  const std::string cookie = Login();
  auto res = api_->Handle(Authed(http::verb::get, "/api/state", cookie));
  EXPECT_EQ(res.result(), http::status::ok);
  EXPECT_TRUE(Body(res).value("ok", false));
  auto forged = Authed(http::verb::get, "/api/state", "swimcap_session=00000000000000000000000000000000");
  EXPECT_EQ(api_->Handle(forged).result(), http::status::unauthorized);

  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/logout", cookie)).result(), http::status::ok);
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/state", cookie)).result(), http::status::unauthorized);
}

TEST_F(ConsoleApiTest, SessionsExpire) {
  options_.session_ttl = Milliseconds(50);
  Make();
  const std::string cookie = Login();
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/state", cookie)).result(), http::status::ok);
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  auto res = api_->Handle(Authed(http::verb::get, "/api/state", cookie));
  EXPECT_EQ(res.result(), http::status::unauthorized);
  EXPECT_NE(res.body().find("expired"), std::string::npos);
}

TEST_F(ConsoleApiTest, RepeatedWrongTokensAreThrottled) {
  for (int i = 0; i < options_.max_failed_logins_per_minute; ++i) {
    EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", R"({"token":"guess-guess-guess-1"})")).result(),
              http::status::unauthorized);
  }
  // Even the right token waits now: guessing cannot continue at full speed.
  EXPECT_EQ(api_->Handle(Req(http::verb::post, "/api/login", json{{"token", kToken}}.dump())).result(),
            http::status::too_many_requests);
}

TEST_F(ConsoleApiTest, BearerTokenForScripts) {
  auto r = Req(http::verb::get, "/api/state");
  r.set(http::field::authorization, std::string("Bearer ") + kToken);
  EXPECT_EQ(api_->Handle(r).result(), http::status::ok);
  r.set(http::field::authorization, "Bearer nope");
  EXPECT_EQ(api_->Handle(r).result(), http::status::unauthorized);
  r.set(http::field::authorization, std::string("Basic ") + kToken);
  EXPECT_EQ(api_->Handle(r).result(), http::status::unauthorized);
}

TEST_F(ConsoleApiTest, NoStateChangeOverGetAndPostsNeedJsonAndSameOrigin) {
  AllCamerasLive();
  const std::string cookie = Login();
  for (const char* t : {"/api/take/start", "/api/take/stop", "/api/take/abort", "/api/notes", "/api/logout"}) {
    auto res = api_->Handle(Authed(http::verb::get, t, cookie));
    EXPECT_EQ(res.result(), http::status::method_not_allowed) << t;
    EXPECT_EQ(res[http::field::allow], "POST");
  }
  EXPECT_TRUE(backend_.started().empty());
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/state", cookie)).result(), http::status::method_not_allowed);

  auto form = Authed(http::verb::post, "/api/take/start", cookie, "name=x");
  form.set(http::field::content_type, "application/x-www-form-urlencoded");
  EXPECT_EQ(api_->Handle(form).result(), http::status::unsupported_media_type);
  auto cross = Authed(http::verb::post, "/api/take/start", cookie, "{}");
  cross.set(http::field::origin, "http://evil.example");
  EXPECT_EQ(api_->Handle(cross).result(), http::status::forbidden);
  EXPECT_TRUE(backend_.started().empty());
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, "[1,2")).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, R"({"name":7})")).result(),
            http::status::bad_request);
  EXPECT_TRUE(backend_.started().empty());

  auto same = Authed(http::verb::post, "/api/take/start", cookie, R"({"name":"crawl1"})");
  same.set(http::field::origin, "http://127.0.0.1:8080");
  auto res = api_->Handle(same);
  EXPECT_EQ(res.result(), http::status::ok) << res.body();
  EXPECT_EQ(backend_.started(), std::vector<std::string>{"crawl1"});
}

TEST_F(ConsoleApiTest, StartNeedsEveryCameraLiveUnlessOverridden) {
  Refresh();  // node connected, but no thumbnails yet: cameras not live
  const std::string cookie = Login();
  auto res = api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, R"({"name":"crawl1"})"));
  EXPECT_EQ(res.result(), http::status::conflict);
  EXPECT_EQ(Body(res)["blockers"].size(), 2u) << res.body();
  EXPECT_TRUE(backend_.started().empty());

  res = api_->Handle(Authed(http::verb::post, "/api/take/start", cookie,
                            R"({"name":"crawl1","override":true,"reason":"cam1 lens fogged"})"));
  EXPECT_EQ(res.result(), http::status::ok) << res.body();
  EXPECT_TRUE(Body(res).value("override", false));
  Refresh();
  const json st = state_->ToJson(NowMonotonic());
  ASSERT_TRUE(st["take"].is_object());
  const json notes = st["take"]["notes"];
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0]["kind"], "override");
  EXPECT_NE(notes[0]["text"].get<std::string>().find("cam1 lens fogged"), std::string::npos);

  // Second start while recording: the daemon's state error comes back as 409.
  AllCamerasLive();
  res = api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, R"({"name":"crawl2"})"));
  EXPECT_EQ(res.result(), http::status::conflict) << res.body();
  EXPECT_EQ(Body(res)["error"]["code"], "wrong-state");
}

TEST_F(ConsoleApiTest, TakeCycleNotesAndAutoName) {
  AllCamerasLive();
  const std::string cookie = Login();
  auto res = api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, "{}"));
  ASSERT_EQ(res.result(), http::status::ok) << res.body();
  EXPECT_EQ(backend_.started(), std::vector<std::string>{"take1"});
  res = api_->Handle(Authed(http::verb::post, "/api/take/stop", cookie, ""));
  ASSERT_EQ(res.result(), http::status::ok) << res.body();
  Refresh();
  res = api_->Handle(Authed(http::verb::post, "/api/notes", cookie, R"({"text":"good stroke"})"));
  ASSERT_EQ(res.result(), http::status::ok) << res.body();
  EXPECT_EQ(Body(res)["note"]["take"], "001");
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/notes", cookie, R"({"text":""})")).result(),
            http::status::bad_request);
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/notes", cookie, R"({"take":"077","text":"x"})")).result(),
            http::status::not_found);
  res = api_->Handle(Authed(http::verb::get, "/api/takes", cookie));
  const json takes = Body(res)["takes"];
  ASSERT_EQ(takes.size(), 1u);
  EXPECT_EQ(takes[0]["duration_ns"], 4000000000LL);
  EXPECT_EQ(takes[0]["notes"][0]["text"], "good stroke");
  EXPECT_EQ(state_->ToJson(NowMonotonic())["next_take_name"], "take2");
  // Stop again: nothing is recording.
  EXPECT_EQ(api_->Handle(Authed(http::verb::post, "/api/take/stop", cookie, "")).result(), http::status::conflict);
}

TEST_F(ConsoleApiTest, PreviewsAreServedAsJpeg) {
  AllCamerasLive();
  const std::string cookie = Login();
  auto res = api_->Handle(Authed(http::verb::get, "/api/preview?camera=n1%2Fcam0&v=3", cookie));
  ASSERT_EQ(res.result(), http::status::ok);
  EXPECT_EQ(res[http::field::content_type], "image/jpeg");
  EXPECT_EQ(res.body(), std::string("\xFF\xD8\xFF\xE0jpeg-of-n1/cam0"));
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/preview?camera=n9/cam0", cookie)).result(), http::status::not_found);
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/preview?camera=%zz", cookie)).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/preview?camera=%4", cookie)).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/preview", cookie)).result(), http::status::bad_request);
  EXPECT_EQ(api_->Handle(Req(http::verb::get, "/api/preview?camera=n1/cam0")).result(), http::status::unauthorized);
}

TEST_F(ConsoleApiTest, UnknownEndpointsAndPlainGetOnWs) {
  const std::string cookie = Login();
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/api/nothing", cookie)).result(), http::status::not_found);
  EXPECT_EQ(api_->Handle(Authed(http::verb::get, "/ws", cookie)).result(), http::status::upgrade_required);
}

TEST_F(ConsoleApiTest, BackendDownIsBadGatewayAndBlocksStart) {
  backend_.SetReachable(false);
  state_->UpdateStatusError(backend_.Snapshot().error(), NowMonotonic());
  const std::string cookie = Login();
  auto res = api_->Handle(Authed(http::verb::post, "/api/take/start", cookie, "{}"));
  EXPECT_EQ(res.result(), http::status::conflict);
  EXPECT_NE(res.body().find("unreachable"), std::string::npos);
}

TEST(ParseRequest, LimitsAndMalformedInput) {
  ConsoleOptions o;
  auto good = ParseRequest("POST /api/login HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 2\r\n\r\n{}", o);
  ASSERT_TRUE(good.ok) << good.failure.message;
  EXPECT_EQ(good.request.target(), "/api/login");
  EXPECT_EQ(good.request.body(), "{}");

  auto bad = ParseRequest("GARBAGE\r\n\r\n", o);
  EXPECT_FALSE(bad.ok);
  EXPECT_EQ(bad.failure.status, http::status::bad_request);
  EXPECT_FALSE(ParseRequest("GET / HTTP/1.1\r\nHost 127.0.0.1\r\n\r\n", o).ok);
  EXPECT_FALSE(ParseRequest("GET / HTTP/1.1\r\nContent-Length: -1\r\n\r\n", o).ok);
  EXPECT_FALSE(ParseRequest("GET / HTTP/1.1\r\nContent-Length: 5\r\n\r\nab", o).ok);  // truncated body
  EXPECT_FALSE(ParseRequest("GET / HTTP/1.1\r\nHost: x\r\n", o).ok);                  // headers never end
  EXPECT_FALSE(ParseRequest(std::string("GET /\0 HTTP/1.1\r\n\r\n", 20), o).ok);

  const std::string big_header = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Pad: " + std::string(o.max_header_bytes, 'a') + "\r\n\r\n";
  auto h = ParseRequest(big_header, o);
  EXPECT_FALSE(h.ok);
  EXPECT_EQ(h.failure.status, http::status::request_header_fields_too_large);

  const std::string big_body = "POST /api/notes HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: " +
                               std::to_string(o.max_body_bytes + 1) + "\r\n\r\n" + std::string(o.max_body_bytes + 1, 'x');
  auto b = ParseRequest(big_body, o);
  EXPECT_FALSE(b.ok);
  EXPECT_EQ(b.failure.status, http::status::payload_too_large);

  const std::string chunked_big = "POST /api/notes HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n" +
                                  fmt::format("{:x}\r\n", o.max_body_bytes + 10) + std::string(o.max_body_bytes + 10, 'x') +
                                  "\r\n0\r\n\r\n";
  EXPECT_EQ(ParseRequest(chunked_big, o).failure.status, http::status::payload_too_large);
}

}  // namespace
}  // namespace swimcap::console

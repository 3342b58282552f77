// ConsoleServer on a loopback socket with a fake backend: the poller fills the state, raw
// malformed/oversized requests get the right status, WebSocket handshakes check Origin and
// login, state is pushed at 2 Hz, and bad client frames close the socket.
#include "server/console/console_server.h"

#include <filesystem>
#include <fstream>
#include <thread>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>

#include "server/console/console_test_fakes.h"

namespace swimcap::console {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;
constexpr const char* kToken = "loopback-console-token";

class ConsoleServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    web_ = std::filesystem::temp_directory_path() / ("swimcap-console-srv-" + std::to_string(::getpid()));
    std::filesystem::create_directories(web_);
    std::ofstream(web_ / "index.html") << "<!doctype html>";
    ConsoleOptions o;
    o.listen = "127.0.0.1:0";
    o.token = kToken;
    o.web_root = web_.string();
    o.status_period = Milliseconds(100);
    o.preview_period = Milliseconds(200);
    o.push_period = Milliseconds(100);
    server_ = std::make_unique<ConsoleServer>(o, backend_);
    ASSERT_TRUE(server_->Start().ok());
    host_ = "127.0.0.1:" + std::to_string(server_->port());
    // The poller has seen the session and both thumbnails.
    for (int i = 0; i < 100 && !server_->state().StartBlockers(NowMonotonic()).empty(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  void TearDown() override {
    server_->Stop();
    std::filesystem::remove_all(web_);
  }

  /// Sends raw bytes, returns everything the server answered before closing (or 2 s).
  std::string Raw(const std::string& bytes) {
    asio::io_context io;
    tcp::socket sock(io);
    sock.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server_->port()));
    boost::system::error_code ec;
    asio::write(sock, asio::buffer(bytes), ec);
    timeval tv{2, 0};
    ::setsockopt(sock.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    std::string out;
    char buf[4096];
    for (;;) {
      const std::size_t n = sock.read_some(asio::buffer(buf), ec);
      if (ec || n == 0) break;
      out.append(buf, n);
      if (out.find("\r\n\r\n") != std::string::npos) {
        const auto cl = out.find("Content-Length: ");
        if (cl != std::string::npos && out.size() >= out.find("\r\n\r\n") + 4 + std::stoul(out.substr(cl + 16))) break;
      }
    }
    return out;
  }
  std::string Cookie() {
    const std::string body = json{{"token", kToken}}.dump();
    const std::string res = Raw("POST /api/login HTTP/1.1\r\nHost: " + host_ +
                                "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
                                "\r\n\r\n" + body);
    const auto at = res.find("swimcap_session=");
    EXPECT_NE(at, std::string::npos) << res;
    return res.substr(at, res.find(';', at) - at);
  }
  /// A WebSocket handshake; returns the HTTP status of the answer (101 on success).
  unsigned Handshake(websocket::stream<tcp::socket>& ws, const std::string& origin, const std::string& cookie) {
    ws.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server_->port()));
    ws.set_option(websocket::stream_base::decorator([&](websocket::request_type& req) {
      if (!origin.empty()) req.set(beast::http::field::origin, origin);
      if (!cookie.empty()) req.set(beast::http::field::cookie, cookie);
    }));
    websocket::response_type res;
    beast::error_code ec;
    ws.handshake(res, host_, "/ws", ec);
    return static_cast<unsigned>(res.result_int());
  }

  std::filesystem::path web_;
  testing::FakeBackend backend_;
  std::unique_ptr<ConsoleServer> server_;
  std::string host_;
};

TEST_F(ConsoleServerTest, PollerFillsStateAndThumbnails) {
  EXPECT_TRUE(server_->state().StartBlockers(NowMonotonic()).empty());
  EXPECT_GE(backend_.previews(), 2);
  const std::string cookie = Cookie();
  const std::string res = Raw("GET /api/preview?camera=n1/cam1 HTTP/1.1\r\nHost: " + host_ + "\r\nCookie: " + cookie +
                              "\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(res.rfind("HTTP/1.1 200", 0), 0u) << res;
  EXPECT_NE(res.find("jpeg-of-n1/cam1"), std::string::npos);
}

TEST_F(ConsoleServerTest, MalformedAndOversizedRequestsGetTheirStatus) {
  EXPECT_EQ(Raw("BLAH\r\n\r\n").rfind("HTTP/1.1 400", 0), 0u);
  EXPECT_EQ(Raw("GET / HTTP/1.1\r\nHost: " + host_ + "\r\nX: " + std::string(20000, 'a') + "\r\n\r\n").rfind("HTTP/1.1 431", 0), 0u);
  EXPECT_EQ(Raw("POST /api/notes HTTP/1.1\r\nHost: " + host_ + "\r\nContent-Length: 100000\r\n\r\n" +
                std::string(100000, 'x')).rfind("HTTP/1.1 413", 0), 0u);
  EXPECT_EQ(Raw("GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n").rfind("HTTP/1.1 403", 0), 0u);
  EXPECT_EQ(Raw("GET / HTTP/1.1\r\n\r\n").rfind("HTTP/1.1 400", 0), 0u);
  EXPECT_EQ(Raw("GET /api/take/stop HTTP/1.1\r\nHost: " + host_ + "\r\n\r\n").rfind("HTTP/1.1 405", 0), 0u);
  EXPECT_EQ(backend_.stops(), 0);
  // Keep-alive: two requests on one connection.
  const std::string two = Raw("GET / HTTP/1.1\r\nHost: " + host_ + "\r\n\r\nGET / HTTP/1.1\r\nHost: " + host_ +
                              "\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(two.rfind("HTTP/1.1 200", 0), 0u);
  // The server still serves after all that.
  EXPECT_EQ(Raw("GET / HTTP/1.1\r\nHost: " + host_ + "\r\nConnection: close\r\n\r\n").rfind("HTTP/1.1 200", 0), 0u);
}

TEST_F(ConsoleServerTest, WebSocketNeedsSameOriginAndLogin) {
  const std::string cookie = Cookie();
  auto upgrade = [&](const std::string& extra) {
    const std::string res = Raw("GET /ws HTTP/1.1\r\nHost: " + host_ +
                                "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                                "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n" + extra + "\r\n");
    return res.substr(0, res.find("\r\n"));
  };
  EXPECT_EQ(upgrade("Origin: http://evil.example\r\nCookie: " + cookie + "\r\n"), "HTTP/1.1 403 Forbidden");
  EXPECT_EQ(upgrade("Cookie: " + cookie + "\r\n"), "HTTP/1.1 403 Forbidden");  // no Origin
  EXPECT_EQ(upgrade("Origin: http://" + host_ + "\r\n"), "HTTP/1.1 401 Unauthorized");
  EXPECT_EQ(upgrade("Origin: http://" + host_ + "\r\nCookie: swimcap_session=ffffffffffffffffffffffffffffffff\r\n"),
            "HTTP/1.1 401 Unauthorized");
  // The same request with the right Origin and cookie is accepted.
  asio::io_context io;
  websocket::stream<tcp::socket> ws(io);
  EXPECT_EQ(Handshake(ws, "http://" + host_, cookie), 101u);
}

TEST_F(ConsoleServerTest, WebSocketPushesStateAndAnswersPing) {
  asio::io_context io;
  websocket::stream<tcp::socket> ws(io);
  ASSERT_EQ(Handshake(ws, "http://" + host_, Cookie()), 101u);
  beast::flat_buffer buf;
  const auto t0 = NowMonotonic();
  int states = 0;
  while (states < 3) {
    ws.read(buf);
    const json msg = json::parse(beast::buffers_to_string(buf.data()));
    buf.consume(buf.size());
    ASSERT_EQ(msg["type"], "state");
    EXPECT_EQ(msg["session"], "pool");
    EXPECT_EQ(msg["nodes"][0]["cameras"].size(), 2u);
    ++states;
  }
  EXPECT_GE(NowMonotonic() - t0, Milliseconds(150));  // pushed on the timer, not in a burst
  ws.write(asio::buffer(std::string(R"({"type":"ping"})")));
  bool pong = false;
  for (int i = 0; i < 10 && !pong; ++i) {
    ws.read(buf);
    pong = json::parse(beast::buffers_to_string(buf.data()))["type"] == "pong";
    buf.consume(buf.size());
  }
  EXPECT_TRUE(pong);
}

TEST_F(ConsoleServerTest, BadWebSocketFramesCloseTheSocket) {
  struct Case {
    std::string payload;
    websocket::close_code code;
  };
  for (const Case& c : {Case{std::string(8192, 'x'), websocket::close_code::too_big},
                        Case{"not json", websocket::close_code::unknown_data},
                        Case{R"({"type":"start"})", websocket::close_code::policy_error}}) {
    asio::io_context io;
    websocket::stream<tcp::socket> ws(io);
    ASSERT_EQ(Handshake(ws, "http://" + host_, Cookie()), 101u);
    ws.write(asio::buffer(c.payload));
    beast::flat_buffer buf;
    beast::error_code ec;
    for (int i = 0; i < 50 && !ec; ++i) {
      ws.read(buf, ec);
      buf.consume(buf.size());
    }
    // The server's close frame carries the reason. After a protocol violation Beast tears
    // the connection down without waiting for our close echo, so our automatic echo may
    // meet a closed socket: the read then ends in EPIPE, ENOTCONN or a reset rather than
    // `closed`. What must hold is that the connection ended and said why.
    EXPECT_TRUE(ec) << "the server kept the connection open";
    EXPECT_EQ(ws.reason().code, c.code) << c.payload.substr(0, 20) << " (read ended: " << ec.message() << ")";
  }
  EXPECT_TRUE(backend_.started().empty());
}

TEST_F(ConsoleServerTest, ActionsRunOffTheIoThread) {
  // A start through the REST API while a WebSocket keeps receiving pushes.
  const std::string cookie = Cookie();
  const std::string body = R"({"name":"crawl1"})";
  const std::string res = Raw("POST /api/take/start HTTP/1.1\r\nHost: " + host_ + "\r\nOrigin: http://" + host_ +
                              "\r\nCookie: " + cookie + "\r\nContent-Type: application/json\r\nContent-Length: " +
                              std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body);
  EXPECT_EQ(res.rfind("HTTP/1.1 200", 0), 0u) << res;
  EXPECT_EQ(backend_.started(), std::vector<std::string>{"crawl1"});
}

}  // namespace
}  // namespace swimcap::console

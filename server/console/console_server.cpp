#include "server/console/console_server.h"

#include <array>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "common/log.h"

namespace swimcap::console {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;

namespace {

std::chrono::nanoseconds Chrono(Duration d) { return std::chrono::nanoseconds(d.count()); }

bool IsHttpParseError(const boost::system::error_code& ec) {
  return ec.category() == beast::http::make_error_code(beast::http::error::need_more).category() &&
         ec != beast::http::error::end_of_stream;
}

/// Counts a connection for its lifetime (moved from the HTTP session to the WebSocket).
class ConnectionSlot {
 public:
  explicit ConnectionSlot(std::atomic<std::size_t>& n) : n_(&n) { n_->fetch_add(1); }
  ConnectionSlot(ConnectionSlot&& o) noexcept : n_(std::exchange(o.n_, nullptr)) {}
  ConnectionSlot& operator=(ConnectionSlot&&) = delete;
  ~ConnectionSlot() { if (n_) n_->fetch_sub(1); }

 private:
  std::atomic<std::size_t>* n_;
};

}  // namespace

struct ConsoleServer::Impl {
  Impl(ConsoleOptions o, ConsoleBackend& b)
      : options(std::move(o)), backend(b), state(options.state), api(options, backend, state) {}

  ConsoleOptions options;
  ConsoleBackend& backend;
  ConsoleState state;
  ConsoleApi api;
  // Declared before io: sessions destroyed with io's pending handlers still count down.
  std::atomic<std::size_t> connections{0};
  asio::io_context io;
  std::optional<asio::thread_pool> workers;
  std::optional<tcp::acceptor> acceptor;
  std::thread io_thread, poll_thread;
  std::atomic<bool> started{false};
  std::mutex poll_mu;
  std::condition_variable poll_cv;
  bool stopping = false;
  std::uint16_t bound_port = 0;
  std::shared_ptr<spdlog::logger> log = log::Get("server.console");

  void Accept();
  void PollLoop();
};

namespace {

class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket socket, ConsoleServer::Impl& impl, std::string session, ConnectionSlot slot)
      : ws_(std::move(socket)), timer_(ws_.get_executor()), impl_(impl), session_(std::move(session)),
        slot_(std::move(slot)) {}

  void Run(Request req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(impl_.options.max_ws_message_bytes);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(beast::http::field::server, "swimcap-console"); }));
    auto req_ptr = std::make_shared<Request>(std::move(req));
    ws_.async_accept(*req_ptr, [self = shared_from_this(), req_ptr](beast::error_code ec) {
      if (ec) return;
      self->PushState();
      self->Read();
      self->Tick();
    });
  }

 private:
  void Read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {  // closed, timed out, or too big (Beast already sent close 1009)
        self->closed_ = true;
        self->timer_.cancel();
        return;
      }
      const std::string text = beast::buffers_to_string(self->buffer_.data());
      self->buffer_.consume(self->buffer_.size());
      const json msg = self->ws_.got_text() ? json::parse(text, nullptr, false) : json();
      if (!msg.is_object() || !msg.contains("type") || !msg["type"].is_string()) {
        return self->Close(websocket::close_code::unknown_data, "messages are JSON objects with a type");
      }
      const std::string type = msg["type"].get<std::string>();
      if (type == "ping") {
        self->Queue(json{{"type", "pong"}}.dump());
      } else if (type == "state") {
        self->PushState();
      } else {
        return self->Close(websocket::close_code::policy_error, "unknown message type (ping, state)");
      }
      self->Read();
    });
  }

  void Tick() {
    timer_.expires_after(Chrono(impl_.options.push_period));
    timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) return;
      if (!self->impl_.api.SessionValid(self->session_)) {
        return self->Close(websocket::close_code::policy_error, "session expired");
      }
      self->PushState();
      self->Tick();
    });
  }

  void PushState() { Queue(impl_.state.ToJson(NowMonotonic()).dump()); }

  void Queue(std::string text) {
    if (closed_) return;
    if (queue_.size() >= 4) return;  // a slow client misses pushes rather than growing a backlog
    queue_.push_back(std::move(text));
    if (queue_.size() == 1) Write();
  }

  void Write() {
    ws_.text(true);
    ws_.async_write(asio::buffer(queue_.front()), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->closed_ = true;
        self->timer_.cancel();
        return;
      }
      self->queue_.pop_front();
      if (!self->queue_.empty() && !self->closed_) self->Write();
    });
  }

  void Close(websocket::close_code code, const char* why) {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    ws_.async_close(websocket::close_reason(code, why), [self = shared_from_this()](beast::error_code) {});
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  asio::steady_timer timer_;
  ConsoleServer::Impl& impl_;
  std::string session_;
  ConnectionSlot slot_;
  std::deque<std::string> queue_;
  bool closed_ = false;
};

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, ConsoleServer::Impl& impl)
      : stream_(std::move(socket)), impl_(impl), slot_(impl.connections) {}

  void Run() { Read(); }

 private:
  void Read() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(impl_.options.max_header_bytes));
    parser_->body_limit(impl_.options.max_body_bytes);
    stream_.expires_after(Chrono(impl_.options.request_timeout));
    beast::http::async_read(stream_, buffer_, *parser_,
                            [self = shared_from_this()](beast::error_code ec, std::size_t) { self->OnRead(ec); });
  }

  void OnRead(beast::error_code ec) {
    if (ec == beast::http::error::end_of_stream) {
      stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
      return;
    }
    if (ec) {
      if (IsHttpParseError(ec)) {
        Write(std::make_shared<Response>(
            ErrorResponse(StatusForParseError(ec), "invalid-argument", "malformed request: " + ec.message())));
      }
      return;  // timeout or reset: just close
    }
    Request req = parser_->release();
    if (websocket::is_upgrade(req)) {
      std::string session;
      if (auto bad = impl_.api.CheckUpgrade(req, session)) {
        return Write(std::make_shared<Response>(std::move(*bad)));
      }
      stream_.expires_never();
      auto ws = std::make_shared<WsSession>(stream_.release_socket(), impl_, std::move(session), std::move(slot_));
      ws->Run(std::move(req));
      return;
    }
    stream_.expires_never();
    auto req_ptr = std::make_shared<Request>(std::move(req));
    asio::post(*impl_.workers, [self = shared_from_this(), req_ptr] {
      auto res = std::make_shared<Response>(self->impl_.api.Handle(*req_ptr));
      asio::post(self->stream_.get_executor(), [self, res] { self->Write(res); });
    });
  }

  void Write(std::shared_ptr<Response> res) {
    stream_.expires_after(Chrono(impl_.options.request_timeout));
    beast::http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (!res->keep_alive()) {
        self->stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
        self->Drain();
        return;
      }
      self->buffer_.consume(self->buffer_.size());
      self->Read();
    });
  }

  // Lingering close (RFC 9112 9.6): read and discard what the client still sends (say the
  // rest of an oversized request) for up to 2 s, so closing does not reset the connection
  // and destroy the error response before the client has read it.
  void Drain() {
    stream_.expires_after(std::chrono::seconds(2));
    stream_.async_read_some(asio::buffer(drain_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (!ec) self->Drain();
    });
  }

  std::array<char, 4096> drain_{};
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<beast::http::request_parser<beast::http::string_body>> parser_;
  ConsoleServer::Impl& impl_;
  ConnectionSlot slot_;
};

}  // namespace

void ConsoleServer::Impl::Accept() {
  acceptor->async_accept(asio::make_strand(io), [this](beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted) return;
    if (!ec) {
      if (connections.load() >= options.max_connections) {
        socket.close(ec);
      } else {
        std::make_shared<HttpSession>(std::move(socket), *this)->Run();
      }
    }
    Accept();
  });
}

void ConsoleServer::Impl::PollLoop() {
  MonotonicTime next_status;
  std::map<std::string, MonotonicTime> next_preview;
  std::unique_lock lock(poll_mu);
  while (!stopping) {
    lock.unlock();
    MonotonicTime now = NowMonotonic();
    if (!next_status.valid() || now >= next_status) {
      next_status = now + options.status_period;
      auto status = backend.Snapshot();
      if (status) {
        state.UpdateStatus(*status, NowMonotonic());
        if (auto takes = backend.Takes()) state.UpdateTakes(*takes);
      } else {
        state.UpdateStatusError(status.error(), NowMonotonic());
      }
    }
    for (const auto& cam : state.LiveNodeCameras()) {
      now = NowMonotonic();
      auto& due = next_preview[cam];
      if (due.valid() && now < due) continue;
      due = now + options.preview_period;
      auto p = backend.GetPreview(cam, options.preview_max_width);
      if (p) {
        p->camera = cam;
        state.UpdatePreview(std::move(*p), NowMonotonic());
      } else {
        state.UpdatePreviewError(cam, p.error(), NowMonotonic());
      }
    }
    lock.lock();
    poll_cv.wait_for(lock, std::chrono::milliseconds(50), [this] { return stopping; });
  }
}

ConsoleServer::ConsoleServer(ConsoleOptions options, ConsoleBackend& backend)
    : impl_(std::make_unique<Impl>(std::move(options), backend)) {}

ConsoleServer::~ConsoleServer() { Stop(); }

Status ConsoleServer::Start() {
  Impl& s = *impl_;
  SWIMCAP_RETURN_IF_ERROR(s.options.Check());
  const auto colon = s.options.listen.rfind(':');
  std::string host = s.options.listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = -1;
  try {
    port = std::stoi(s.options.listen.substr(colon + 1));
  } catch (const std::exception&) {
  }
  if (port < 0 || port > 65535) {
    return MakeError(ErrorCode::kInvalidArgument, "console.listen '{}': bad port", s.options.listen);
  }
  beast::error_code ec;
  const auto addr = asio::ip::make_address(host, ec);
  if (ec) return MakeError(ErrorCode::kInvalidArgument, "console.listen '{}': bad address: {}", s.options.listen, ec.message());
  const tcp::endpoint ep(addr, static_cast<std::uint16_t>(port));
  s.acceptor.emplace(s.io);
  if (s.acceptor->open(ep.protocol(), ec); ec) return MakeError(ErrorCode::kIo, "console {}: open: {}", s.options.listen, ec.message());
  s.acceptor->set_option(asio::socket_base::reuse_address(true), ec);
  if (s.acceptor->bind(ep, ec); ec) return MakeError(ErrorCode::kUnavailable, "console {}: bind: {}", s.options.listen, ec.message());
  if (s.acceptor->listen(asio::socket_base::max_listen_connections, ec); ec) {
    return MakeError(ErrorCode::kUnavailable, "console {}: listen: {}", s.options.listen, ec.message());
  }
  s.bound_port = s.acceptor->local_endpoint().port();
  s.workers.emplace(2);
  s.Accept();
  s.io_thread = std::thread([&s] { s.io.run(); });
  s.poll_thread = std::thread([&s] { s.PollLoop(); });
  s.started = true;
  s.log->info("console on http://{}:{}/ (web root {})", host, s.bound_port, s.options.web_root);
  return OkStatus();
}

void ConsoleServer::Stop() {
  Impl& s = *impl_;
  if (!s.started.exchange(false)) return;
  {
    std::lock_guard lock(s.poll_mu);
    s.stopping = true;
  }
  s.poll_cv.notify_all();
  if (s.poll_thread.joinable()) s.poll_thread.join();
  asio::post(s.io, [&s] {
    beast::error_code ec;
    s.acceptor->close(ec);
  });
  s.workers->join();
  s.io.stop();
  if (s.io_thread.joinable()) s.io_thread.join();
}

std::uint16_t ConsoleServer::port() const { return impl_->bound_port; }
ConsoleState& ConsoleServer::state() { return impl_->state; }
ConsoleApi& ConsoleServer::api() { return impl_->api; }

}  // namespace swimcap::console

#include "server/session_server.h"

#include <atomic>
#include <condition_variable>
#include <csignal>
#include <future>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <boost/asio.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml.hpp>

#include "capture/camera.h"
#include "common/config.h"
#include "client/clocksync/udp_socket.h"
#include "proto/datagram.h"
#include "proto/framing.h"
#include "proto/hello_auth.h"
#include "proto/messages.h"
#include "server/clock_responder.h"
#include "server/control_channel.h"
#include "server/node_registry.h"
#include "server/take_state.h"

namespace swimcap::server {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using nlohmann::json;

SessionTime SessionNow() { return SessionTime::FromNs(NowMonotonic().ns()); }

Result<sockaddr_in> ParseTarget(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) {
    return MakeError(ErrorCode::kInvalidArgument, "trigger target '{}' must be host:port", text);
  }
  int port = 0;
  try {
    port = std::stoi(text.substr(colon + 1));
  } catch (...) {
    port = 0;
  }
  if (port <= 0 || port > 65535) {
    return MakeError(ErrorCode::kInvalidArgument, "trigger target '{}': bad port", text);
  }
  return clocksync::ParseIpv4Endpoint(text.substr(0, colon), static_cast<std::uint16_t>(port),
                                      "trigger target");
}

const char* ProtoNodeStateName(proto::NodeState s) {
  switch (s) {
    case proto::NODE_STATE_IDLE: return "idle";
    case proto::NODE_STATE_ARMED: return "armed";
    case proto::NODE_STATE_RECORDING: return "recording";
    case proto::NODE_STATE_STOPPING: return "stopping";
    case proto::NODE_STATE_ERROR: return "error";
    default: return "unspecified";
  }
}

CameraCounts CameraCountsFromProto(const proto::CameraStatus& cam) {
  CameraCounts c;
  c.camera_id = cam.camera_id();
  c.fps = cam.fps();
  c.frames_captured = cam.frames_captured();
  c.frames_written = cam.frames_written();
  c.drops_device_gap = cam.drops().device_gap();
  c.drops_queue_overflow = cam.drops().queue_overflow();
  c.drops_damaged = cam.drops().damaged();
  c.drops_write_error = cam.drops().write_error();
  c.queue_depth = cam.queue_depth();
  c.queue_capacity = cam.queue_capacity();
  c.last_error = cam.last_error();
  c.state = cam.state() == proto::CAMERA_STATE_OK ? "ok" : cam.state() == proto::CAMERA_STATE_LOST ? "lost" : "";
  c.reopens = cam.reopens();
  return c;
}

// The console and swimcapctl read this shape (docs/console-api.md, docs/protocol.md).
json CameraJson(const CameraCounts& c) {
  return {{"camera", c.camera_id}, {"fps", c.fps}, {"frames_captured", c.frames_captured},
          {"frames_written", c.frames_written},
          {"drops", {{"device_gap", c.drops_device_gap}, {"queue_overflow", c.drops_queue_overflow},
                     {"damaged", c.drops_damaged}, {"write_error", c.drops_write_error}, {"total", c.drops_total()}}},
          {"queue_depth", c.queue_depth}, {"queue_capacity", c.queue_capacity}, {"last_error", c.last_error},
          {"state", c.state}, {"reopens", c.reopens}};
}

// A Hello's negotiated format in the names node.toml and the console use ("gray",
// "bottom-first"); the proto enums mirror capture's, shifted by their UNSPECIFIED zero.
json FormatJson(const proto::VideoFormat& f) {
  auto pixel = [&]() -> std::string {
    const int v = static_cast<int>(f.pixel_format()) - 1;
    if (v < 0 || v > static_cast<int>(capture::PixelFormat::kDv)) return "unknown";
    return capture::PixelFormatName(static_cast<capture::PixelFormat>(v));
  };
  auto order = [&]() -> std::string {
    const int v = static_cast<int>(f.field_order()) - 1;
    if (v < 0 || v > static_cast<int>(capture::FieldOrder::kUnknown)) return "unknown";
    return capture::FieldOrderName(static_cast<capture::FieldOrder>(v));
  };
  return {{"pixel_format", pixel()}, {"width", f.width()}, {"height", f.height()},
          {"rate_num", f.rate_num()}, {"rate_den", f.rate_den()}, {"field_order", order()}};
}

json AckJson(const AckRecord& ack) {
  json j = {{"ok", ack.ok}, {"received_ns", ack.received.ns()}, {"late", ack.late}};
  if (!ack.ok) j["error"] = ack.error;
  if (ack.first_kept_frame_ns) j["first_kept_frame_ns"] = *ack.first_kept_frame_ns;
  if (ack.last_kept_frame_ns) j["last_kept_frame_ns"] = *ack.last_kept_frame_ns;
  if (!ack.cameras.empty()) {
    json cams = json::array();
    for (const auto& c : ack.cameras) cams.push_back(CameraJson(c));
    j["cameras"] = cams;
  }
  return j;
}

json TakeJson(const TakeInfo& take) {
  json j = {{"number", take.number}, {"id", take.id}, {"name", take.name},
            {"output_dir", take.output_dir}, {"mode", take.immediate ? "immediate" : "scheduled"},
            {"outcome", TakeOutcomeName(take.outcome)}};
  j["t0_ns"] = take.t0.valid() ? json(take.t0.ns()) : json(nullptr);
  j["t1_ns"] = take.t1.valid() ? json(take.t1.ns()) : json(nullptr);
  // What every node reported on disk in its STOP/ABORT ack.
  std::uint64_t total = 0;
  json by_node = json::object();
  for (const auto& [node, frames] : take.frames_written) {
    by_node[node] = frames;
    total += frames;
  }
  j["frames_written"] = by_node;
  j["frames_written_total"] = total;
  return j;
}

}  // namespace

Status ServerOptions::Check() const {
  SWIMCAP_RETURN_IF_ERROR(ValidateTakeName(session_name, "session.name"));
  if (node_output_root.empty() || node_output_root[0] != '/') {
    return MakeError(ErrorCode::kInvalidArgument,
                     "session.node_output_root '{}' must be an absolute path", node_output_root);
  }
  if (log_dir.empty()) return MakeError(ErrorCode::kInvalidArgument, "session.log_dir is empty");
  if (control_token.size() < 16) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "control.token must be at least 16 characters (got {})", control_token.size());
  }
  if (key.size() < proto::kMinKeyBytes) {
    return MakeError(ErrorCode::kInvalidArgument, "security.key must be at least {} bytes",
                     proto::kMinKeyBytes);
  }
  if (trigger_repeats < 1 || trigger_repeats > 10) {
    return MakeError(ErrorCode::kInvalidArgument, "network.trigger_repeats {} must be 1..10",
                     trigger_repeats);
  }
  if (trigger_targets.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "network.trigger_targets is empty");
  }
  for (const auto& t : trigger_targets) SWIMCAP_RETURN_IF_ERROR(ParseTarget(t));
  if (start_lead < Duration(0) || start_lead > Seconds(10) || stop_lead < Duration(0) ||
      stop_lead > Seconds(10)) {
    return MakeError(ErrorCode::kInvalidArgument, "trigger.start_lead_ms/stop_lead_ms must be 0..10000");
  }
  return OkStatus();
}

Status LoadServerConfig(const std::string& path, ServerOptions& o) {
  try {
    auto text = config::ReadTomlText(path);  // UTF-8 checked: toml11 overflows on invalid UTF-8
    if (!text) return text.error();
    std::istringstream stream(*text);
    const auto root = toml::parse(stream, path);
    auto get_str = [&](const char* table, const char* key, std::string& out) {
      if (root.contains(table) && root.at(table).contains(key)) out = toml::find<std::string>(root, table, key);
    };
    auto get_port = [&](const char* table, const char* key, std::uint16_t& out) {
      if (root.contains(table) && root.at(table).contains(key)) {
        const auto v = toml::find<std::int64_t>(root, table, key);
        if (v < 0 || v > 65535) throw std::out_of_range(fmt::format("{}.{} {} is not a port", table, key, v));
        out = static_cast<std::uint16_t>(v);
      }
    };
    // Integers are range-checked before they are narrowed: a value outside the field's type
    // must be refused, never wrapped into a different, valid-looking setting.
    auto get_int = [&](const char* table, const char* key, std::int64_t lo, std::int64_t hi) -> std::optional<std::int64_t> {
      if (!root.contains(table) || !root.at(table).contains(key)) return std::nullopt;
      const auto v = toml::find<std::int64_t>(root, table, key);
      if (v < lo || v > hi) throw std::out_of_range(fmt::format("{}.{} {} must be {}..{}", table, key, v, lo, hi));
      return v;
    };
    auto get_ms = [&](const char* table, const char* key, Duration& out) {
      // 0..1 h: the largest any trigger lead or timeout could sensibly be, far from overflow.
      if (const auto v = get_int(table, key, 0, 3'600'000)) out = Milliseconds(*v);
    };
    for (const auto& [table, _] : root.as_table()) {
      static const char* known[] = {"session", "network", "control", "trigger", "security",
                                    "console"};  // [console]: server/console/console_config.h
      bool ok = false;
      for (const char* k : known) ok = ok || table == k;
      if (!ok) return MakeError(ErrorCode::kInvalidArgument, "{}: unknown table [{}]", path, table);
    }
    get_str("session", "name", o.session_name);
    get_str("session", "node_output_root", o.node_output_root);
    get_str("session", "log_dir", o.log_dir);
    if (const auto v = get_int("session", "first_take_number", 0, std::numeric_limits<std::uint32_t>::max())) {
      o.first_take_number = static_cast<std::uint32_t>(*v);
    }
    get_str("network", "bind", o.bind_host);
    get_port("network", "node_port", o.node_port);
    get_port("network", "clock_port", o.clock_port);
    if (root.contains("network") && root.at("network").contains("trigger_targets")) {
      o.trigger_targets = toml::find<std::vector<std::string>>(root, "network", "trigger_targets");
    }
    if (const auto v = get_int("network", "trigger_repeats", 1, 10)) o.trigger_repeats = static_cast<int>(*v);
    get_str("control", "host", o.control_host);
    get_port("control", "port", o.control_port);
    get_str("control", "token", o.control_token);
    get_ms("trigger", "start_lead_ms", o.start_lead);
    get_ms("trigger", "stop_lead_ms", o.stop_lead);
    get_ms("trigger", "stop_ack_timeout_ms", o.stop_ack_timeout);
    if (const auto v = get_int("security", "key_id", 0, std::numeric_limits<std::uint32_t>::max())) {
      o.key_id = static_cast<std::uint32_t>(*v);
    }
    if (root.contains("security") && root.at("security").contains("key")) {
      auto key = proto::ParseKey(toml::find<std::string>(root, "security", "key"));
      if (!key) return key.error().Context(path + ": security.key");
      o.key = std::move(*key);
    }
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {}", path, e.what());
  }
  return OkStatus();
}

struct SessionServer::Impl {
  struct NodeConn;
  struct CtlConn;

  explicit Impl(ServerOptions o)
      : options(std::move(o)),
        node_acceptor(io),
        ctl_acceptor(io),
        responder(options.key_id, options.key, MakeKeyring()),
        trigger_signer(options.key_id, options.key, "server",
                       proto::DatagramSigner::InitialSequenceFromClock()),
        takes(options.session_name, options.first_take_number) {}

  proto::Keyring MakeKeyring() const {
    proto::Keyring ring;
    (void)ring.Add(options.key_id, options.key);
    return ring;
  }

  // ---- connections -------------------------------------------------------------------
  struct NodeConn : std::enable_shared_from_this<NodeConn> {
    NodeConn(Impl* s, tcp::socket sock) : server(s), socket(std::move(sock)) {
      boost::system::error_code ec;
      auto ep = socket.remote_endpoint(ec);
      peer = ec ? "?" : fmt::format("{}:{}", ep.address().to_string(), ep.port());
      socket.set_option(tcp::no_delay(true), ec);
    }
    void Read() {
      auto self = shared_from_this();
      socket.async_read_some(asio::buffer(buf), [self](boost::system::error_code ec, std::size_t n) {
        if (ec) return self->Close(ec == asio::error::eof ? "peer closed" : ec.message());
        if (auto st = self->decoder.Feed(self->buf.data(), n); !st) {
          return self->Close(st.error().message);
        }
        while (auto env = self->decoder.Next()) {
          if (self->closed) return;
          self->server->OnNodeEnvelope(self, *env);
        }
        if (!self->closed) self->Read();
      });
    }
    void Send(const proto::Envelope& env) {
      if (closed) return;
      auto frame = proto::EncodeFrame(env);
      if (!frame) return;
      out.push_back(std::move(*frame));
      if (!writing) DoWrite();
    }
    void DoWrite() {
      writing = true;
      auto self = shared_from_this();
      asio::async_write(socket, asio::buffer(out.front()), [self](boost::system::error_code ec, std::size_t) {
        self->out.pop_front();
        self->writing = false;
        if (ec) return self->Close(ec.message());
        if (!self->out.empty()) self->DoWrite();
      });
    }
    void Close(const std::string& reason) {
      if (closed) return;
      closed = true;
      boost::system::error_code ec;
      socket.shutdown(tcp::socket::shutdown_both, ec);
      socket.close(ec);
      server->OnNodeClosed(shared_from_this(), reason);
    }
    Impl* server;
    tcp::socket socket;
    proto::FrameDecoder decoder;
    std::array<std::uint8_t, 65536> buf{};
    std::deque<std::vector<std::uint8_t>> out;
    bool writing = false;
    bool closed = false;
    std::string node_id;
    std::string peer;
    proto::HelloChallenge challenge;  ///< sent on accept; the Hello must be signed for it
  };

  struct CtlConn : std::enable_shared_from_this<CtlConn> {
    CtlConn(Impl* s, tcp::socket sock) : server(s), socket(std::move(sock)) {}
    void Read() {
      auto self = shared_from_this();
      socket.async_read_some(asio::buffer(buf), [self](boost::system::error_code ec, std::size_t n) {
        if (ec) return self->Close();
        if (auto st = self->decoder.Feed({self->buf.data(), n}); !st) {
          self->Send(ErrorReply(st.error()));
          return self->Close();
        }
        while (auto msg = self->decoder.Next()) {
          if (self->closed) return;
          self->server->OnControl(self, *msg);
        }
        if (!self->closed) self->Read();
      });
    }
    void Send(const json& reply) {
      if (closed) return;
      out.push_back(EncodeControlFrame(reply));
      if (!writing) DoWrite();
    }
    void DoWrite() {
      writing = true;
      auto self = shared_from_this();
      asio::async_write(socket, asio::buffer(out.front()), [self](boost::system::error_code ec, std::size_t) {
        self->out.pop_front();
        self->writing = false;
        if (ec) return self->Close();
        if (!self->out.empty()) self->DoWrite();
        else if (self->close_after_write) self->Close();
      });
    }
    void SendAndClose(const json& reply) {
      close_after_write = true;
      Send(reply);
    }
    void Close() {
      if (closed) return;
      closed = true;
      boost::system::error_code ec;
      socket.close(ec);
    }
    Impl* server;
    tcp::socket socket;
    ControlDecoder decoder;
    std::array<std::uint8_t, 65536> buf{};
    std::deque<std::vector<std::uint8_t>> out;
    bool writing = false;
    bool closed = false;
    bool close_after_write = false;
  };

  // ---- session log ---------------------------------------------------------------------
  void Log(const std::string& event, json fields = json::object()) {
    fields["event"] = event;
    fields["session_ns"] = SessionNow().ns();
    fields["wall"] = FormatIso8601(NowRealtime());
    log << fields.dump() << '\n';
    log.flush();
    if (take_active()) take_events.push_back(fields);
  }
  bool take_active() const { return takes.state() != TakeState::kIdle; }

  // ---- accept --------------------------------------------------------------------------
  void AcceptNodes() {
    node_acceptor.async_accept([this](boost::system::error_code ec, tcp::socket sock) {
      if (ec) {
        if (ec == asio::error::operation_aborted) return;
      } else {
        auto conn = std::make_shared<NodeConn>(this, std::move(sock));
        auto challenge = proto::MakeHelloChallenge(options.key_id);
        if (!challenge) {
          Log("node_rejected", {{"peer", conn->peer}, {"error", challenge.error().message}});
          conn->Close("no hello challenge");
        } else {
          conn->challenge = *challenge;
          pending_conns.insert(conn);
          proto::Envelope env;
          *env.mutable_hello_challenge() = conn->challenge;
          conn->Send(env);
          conn->Read();
        }
      }
      AcceptNodes();
    });
  }
  void AcceptControl() {
    ctl_acceptor.async_accept([this](boost::system::error_code ec, tcp::socket sock) {
      if (ec) {
        if (ec == asio::error::operation_aborted) return;
      } else {
        std::make_shared<CtlConn>(this, std::move(sock))->Read();
      }
      AcceptControl();
    });
  }

  // ---- node messages -------------------------------------------------------------------
  void ProtocolError(const std::shared_ptr<NodeConn>& conn, const Error& error) {
    proto::Envelope env;
    *env.mutable_error() = proto::ToProtoError(error);
    conn->Send(env);
    Log("node_protocol_error", {{"node", conn->node_id}, {"peer", conn->peer}, {"error", error.message}});
    // Let the error frame go out, then close.
    auto timer = std::make_shared<asio::steady_timer>(io, std::chrono::milliseconds(50));
    timer->async_wait([conn, timer, error](boost::system::error_code) { conn->Close(error.message); });
  }

  void OnNodeEnvelope(const std::shared_ptr<NodeConn>& conn, const proto::Envelope& env) {
    const SessionTime now = SessionNow();
    if (auto st = proto::ValidateEnvelope(env); !st) return ProtocolError(conn, st.error());
    if (conn->node_id.empty()) {
      if (!env.has_hello()) {
        return ProtocolError(conn, MakeError(ErrorCode::kProtocol,
                                             "first message must be hello, got {}",
                                             proto::EnvelopeMessageName(env)));
      }
      return OnHello(conn, env.hello(), now);
    }
    switch (env.message_case()) {
      case proto::Envelope::kStatusReport: return OnStatus(conn, env.status_report(), now);
      case proto::Envelope::kTakeAck: return OnAck(conn, env.take_ack(), now);
      case proto::Envelope::kPreviewReply: return OnPreviewReply(env.preview_reply());
      default:
        return ProtocolError(conn, MakeError(ErrorCode::kProtocol, "a node may not send {}",
                                             proto::EnvelopeMessageName(env)));
    }
  }

  void OnHello(const std::shared_ptr<NodeConn>& conn, const proto::Hello& hello, SessionTime now) {
    proto::NodeConfig config;
    config.set_session_name(options.session_name);
    config.set_output_root(options.node_output_root);
    config.set_take_naming("{session}/{take_id}_{name}");
    proto::Envelope reply;
    *reply.mutable_hello_reply() = proto::MakeHelloReply(hello, config);
    if (reply.hello_reply().accepted()) {
      // Only a Hello signed with the session key for this connection's nonce names a node;
      // anything else is refused and counted, and never replaces a live connection.
      if (auto auth = proto::VerifyHello(hello, conn->challenge, keyring); !auth) {
        hello_auth_rejected++;
        reply.mutable_hello_reply()->set_accepted(false);
        reply.mutable_hello_reply()->clear_config();
        *reply.mutable_hello_reply()->mutable_error() = proto::ToProtoError(auth.error());
      }
    }
    conn->Send(reply);
    if (!reply.hello_reply().accepted()) {
      Log("node_rejected", {{"peer", conn->peer}, {"node", hello.node_id()},
                            {"error", reply.hello_reply().error().message()}});
      auto timer = std::make_shared<asio::steady_timer>(io, std::chrono::milliseconds(50));
      timer->async_wait([conn, timer](boost::system::error_code) { conn->Close("hello rejected"); });
      return;
    }
    pending_conns.erase(conn);
    if (auto it = conns.find(hello.node_id()); it != conns.end() && it->second != conn) {
      auto old = it->second;
      conns.erase(it);
      old->node_id.clear();  // its close must not disconnect the new session
      old->Close("replaced by a new connection of the same node");
    }
    conn->node_id = hello.node_id();
    conns[conn->node_id] = conn;
    std::vector<std::string> devices;
    auto& formats = device_formats[hello.node_id()];
    formats.clear();
    for (const auto& d : hello.devices()) {
      devices.push_back(d.id());
      if (d.formats_size() > 0) formats[d.id()] = FormatJson(d.formats(0));
    }
    const auto& record = registry.Connect(hello.node_id(), hello.hostname(), conn->peer,
                                          hello.software_version(), devices, now);
    Log(record.connections > 1 ? "node_reconnected" : "node_connected",
        {{"node", conn->node_id}, {"peer", conn->peer}, {"host", hello.hostname()},
         {"devices", devices}, {"connections", record.connections}});
    if (take_active()) TellTakeState(conn);
  }

  void OnStatus(const std::shared_ptr<NodeConn>& conn, const proto::StatusReport& report, SessionTime now) {
    NodeStatusUpdate status;
    status.state = ProtoNodeStateName(report.state());
    status.take_id = report.take_id();
    status.disk_free_bytes = report.disk_free_bytes();
    status.clock_synced = report.clock_synced();
    status.clock_offset = Nanoseconds(report.clock_offset_ns());
    status.clock_uncertainty = Nanoseconds(report.clock_uncertainty_ns());
    for (const auto& cam : report.cameras()) {
      status.cameras.push_back(CameraCountsFromProto(cam));
      status.frames_written += cam.frames_written();
      status.frames_dropped += cam.drops().device_gap() + cam.drops().queue_overflow() +
                               cam.drops().write_error();
    }
    (void)registry.UpdateStatus(conn->node_id, status, now);
  }

  void OnAck(const std::shared_ptr<NodeConn>& conn, const proto::TakeAck& ack, SessionTime now) {
    if (ack.node_id() != conn->node_id) {
      return ProtocolError(conn, MakeError(ErrorCode::kProtocol,
                                           "TakeAck.node_id '{}' is not this connection's node '{}'",
                                           ack.node_id(), conn->node_id));
    }
    AckRecord record;
    record.ok = ack.ok();
    if (!ack.ok()) record.error = ack.error().message();
    record.received = now;
    if (ack.has_first_kept_frame_ns()) record.first_kept_frame_ns = ack.first_kept_frame_ns();
    if (ack.has_last_kept_frame_ns()) record.last_kept_frame_ns = ack.last_kept_frame_ns();
    std::uint64_t frames_written = 0;
    for (const auto& cam : ack.cameras()) {
      record.cameras.push_back(CameraCountsFromProto(cam));
      frames_written += cam.frames_written();
    }
    if (ack.cameras_size() > 0) {
      if (auto it = command_take.find(ack.command_id()); it != command_take.end()) {
        (void)takes.NoteFramesWritten(it->second, conn->node_id, frames_written);
      }
    }
    (void)registry.Touch(conn->node_id, now);
    auto st = acks.Ack(ack.command_id(), conn->node_id, record);
    json fields = {{"node", conn->node_id}, {"command_id", ack.command_id()}, {"ok", ack.ok()}};
    if (!ack.ok()) fields["error"] = ack.error().message();
    if (ack.has_first_kept_frame_ns()) fields["first_kept_frame_ns"] = ack.first_kept_frame_ns();
    if (ack.has_last_kept_frame_ns()) fields["last_kept_frame_ns"] = ack.last_kept_frame_ns();
    if (ack.cameras_size() > 0) fields["frames_written"] = frames_written;
    if (!st) fields["note"] = st.error().message;
    Log("ack", fields);
    if (takes.state() == TakeState::kStopping && ack.command_id() == stop_cmd && acks.Complete(stop_cmd)) {
      FinishTake("all nodes acked stop");
    }
  }

  void OnNodeClosed(const std::shared_ptr<NodeConn>& conn, const std::string& reason) {
    pending_conns.erase(conn);
    if (conn->node_id.empty()) return;
    auto it = conns.find(conn->node_id);
    if (it == conns.end() || it->second != conn) return;
    conns.erase(it);
    (void)registry.Disconnect(conn->node_id, SessionNow());
    Log("node_disconnected", {{"node", conn->node_id}, {"reason", reason}});
  }

  // ---- take commands ---------------------------------------------------------------------
  proto::Envelope TakeCommandEnvelope(proto::TakeCommand::Action action, std::uint64_t id,
                                      const TakeInfo& take, SessionTime time) {
    proto::Envelope env;
    auto* cmd = env.mutable_take_command();
    cmd->set_command_id(id);
    cmd->set_action(action);
    cmd->set_take_id(take.id);
    cmd->set_take_name(take.name);
    cmd->set_output_dir(take.output_dir);
    if (time.valid()) cmd->set_session_time_ns(time.ns());
    return env;
  }

  void Broadcast(const proto::Envelope& env) {
    for (auto& [id, conn] : conns) conn->Send(env);
  }

  void SendTrigger(proto::Trigger::Action action, const std::string& take_id, SessionTime time,
                   std::uint64_t sequence) {
    proto::Trigger trigger;
    trigger.set_action(action);
    trigger.set_take_id(take_id);
    trigger.set_session_time_ns(time.ns());
    trigger.set_sequence(sequence);
    auto send_one = [this, trigger] {
      auto datagram = trigger_signer.SignTrigger(trigger, SessionNow());
      if (!datagram) return;
      for (const auto& target : trigger_targets) {
        if (auto st = trigger_socket.SendTo(*datagram, target); !st) {
          Log("trigger_send_error", {{"target", clocksync::FormatEndpoint(target)}, {"error", st.error().message}});
        }
      }
      triggers_sent++;
    };
    send_one();
    for (int i = 1; i < options.trigger_repeats; ++i) {
      auto timer = std::make_shared<asio::steady_timer>(io, options.trigger_repeat_spacing * i);
      timer->async_wait([timer, send_one](boost::system::error_code ec) {
        if (!ec) send_one();
      });
    }
  }

  void TellTakeState(const std::shared_ptr<NodeConn>& conn) {
    const TakeInfo& take = *takes.current();
    conn->Send(TakeCommandEnvelope(proto::TakeCommand::ACTION_ARM, arm_cmd, take, SessionTime::Invalid()));
    acks.AddNode(arm_cmd, conn->node_id);
    if (takes.state() == TakeState::kRecording || takes.state() == TakeState::kStopping) {
      conn->Send(TakeCommandEnvelope(proto::TakeCommand::ACTION_START, start_cmd, take, take.t0));
      acks.AddNode(start_cmd, conn->node_id);
    }
    if (takes.state() == TakeState::kStopping) {
      conn->Send(TakeCommandEnvelope(proto::TakeCommand::ACTION_STOP, stop_cmd, take, take.t1));
      acks.AddNode(stop_cmd, conn->node_id);
    }
    Log("told_take_state", {{"node", conn->node_id}, {"take", take.id}, {"state", TakeStateName(takes.state())}});
  }

  json AckSummary(std::uint64_t cmd) {
    json j = {{"command_id", cmd}, {"missing", acks.Missing(cmd)}, {"failed", acks.Failed(cmd)},
              {"late", acks.Late(cmd)}};
    return j;
  }

  // ---- control -----------------------------------------------------------------------------
  void OnControl(const std::shared_ptr<CtlConn>& conn, const json& msg) {
    const std::string token = msg.value("token", std::string());
    if (!TokenMatches(options.control_token, token)) {
      control_rejected++;
      Log("control_rejected", {{"reason", token.empty() ? "no token" : "bad token"}});
      return conn->SendAndClose(ErrorReply(MakeError(ErrorCode::kAuthentication,
                                                     "control token missing or wrong")));
    }
    const std::string command = msg.value("command", std::string());
    try {
      if (command == "status") return conn->Send(StatusJson());
      if (command == "takes") {
        json list = json::array();
        for (const auto& t : takes.finished()) list.push_back(TakeJson(t));
        return conn->Send({{"ok", true}, {"takes", list}});
      }
      if (command == "start") {
        return CtlStart(conn, msg.value("name", std::string()), msg.value("immediate", false),
                        msg.contains("lead_ms") ? Milliseconds(msg["lead_ms"].get<std::int64_t>())
                                                : options.start_lead);
      }
      if (command == "stop") {
        return CtlStop(conn, msg.contains("lead_ms") ? Milliseconds(msg["lead_ms"].get<std::int64_t>())
                                                     : options.stop_lead);
      }
      if (command == "abort") return CtlAbort(conn);
      if (command == "preview") {
        return CtlPreview(conn, msg.value("camera", std::string()), msg.value("max_width", 320u));
      }
    } catch (const json::exception& e) {
      return conn->Send(ErrorReply(MakeError(ErrorCode::kInvalidArgument, "control request: {}", e.what())));
    }
    conn->Send(ErrorReply(MakeError(ErrorCode::kInvalidArgument,
                                    "unknown command '{}' (status, start, stop, abort, takes, preview)",
                                    command)));
  }

  json StatusJson() {
    const SessionTime now = SessionNow();
    json nodes = json::array();
    for (const auto& n : registry.Snapshot()) {
      json j = {{"node", n.node_id}, {"host", n.host}, {"address", n.address},
                {"connected", n.connected}, {"connections", n.connections},
                {"devices", n.devices}, {"last_seen_ago_ms", (now - n.last_seen).count() / 1000000},
                {"software_version", n.software_version}};
      if (n.has_status) {
        j["state"] = n.status.state;
        j["take"] = n.status.take_id;
        j["clock_synced"] = n.status.clock_synced;
        j["clock_offset_ns"] = n.status.clock_offset.count();
        j["clock_uncertainty_ns"] = n.status.clock_uncertainty.count();
        j["disk_free_bytes"] = n.status.disk_free_bytes;
        j["frames_written"] = n.status.frames_written;
        j["frames_dropped"] = n.status.frames_dropped;
        json cams = json::array();
        const auto formats = device_formats.find(n.node_id);
        for (const auto& c : n.status.cameras) {
          json cam = CameraJson(c);
          if (formats != device_formats.end()) {
            if (const auto f = formats->second.find(c.camera_id); f != formats->second.end()) cam["format"] = f->second;
          }
          cams.push_back(std::move(cam));
        }
        j["cameras"] = cams;
      }
      nodes.push_back(j);
    }
    json j = {{"ok", true}, {"session", options.session_name}, {"state", TakeStateName(takes.state())},
              {"session_ns", now.ns()}, {"nodes", nodes}, {"triggers_sent", triggers_sent},
              {"control_rejected", control_rejected}, {"hello_auth_rejected", hello_auth_rejected}};
    const auto rc = responder.counters();
    j["clock_sync"] = {{"replies", rc.replies}, {"kernel_timestamps", rc.kernel_timestamps},
                       {"rejected", rc.verifier.ToString()}};
    if (takes.current()) j["take"] = TakeJson(*takes.current());
    return j;
  }

  void CtlStart(const std::shared_ptr<CtlConn>& conn, const std::string& name, bool immediate, Duration lead) {
    if (lead < Duration(0) || lead > Seconds(10)) {
      return conn->Send(ErrorReply(MakeError(ErrorCode::kInvalidArgument, "lead_ms must be 0..10000")));
    }
    auto armed = takes.Arm(name);
    if (!armed) return conn->Send(ErrorReply(armed.error()));
    take_events.clear();
    const TakeInfo take = *armed;
    auto nodes = registry.ConnectedIds();
    arm_cmd = next_command++;
    command_take[arm_cmd] = take.id;
    acks.Expect(arm_cmd, "arm " + take.id, nodes, SessionNow() + lead);
    Broadcast(TakeCommandEnvelope(proto::TakeCommand::ACTION_ARM, arm_cmd, take, SessionTime::Invalid()));
    Log("take_armed", {{"take", take.id}, {"name", take.name}, {"output_dir", take.output_dir}, {"nodes", nodes}});

    const SessionTime t0 = immediate ? SessionNow() : SessionNow() + lead;
    (void)takes.Start(t0, immediate);
    start_cmd = next_command++;
    command_take[start_cmd] = take.id;
    acks.Expect(start_cmd, "start " + take.id, nodes, t0);
    SendTrigger(proto::Trigger::ACTION_START, take.id, t0, start_cmd);
    Broadcast(TakeCommandEnvelope(proto::TakeCommand::ACTION_START, start_cmd, take, t0));
    SaveState();
    Log("take_start_scheduled", {{"take", take.id}, {"t0_ns", t0.ns()}, {"mode", immediate ? "immediate" : "scheduled"},
                                 {"lead_ns", immediate ? 0 : lead.count()}});
    // Report the acks as they stand just after T0.
    auto timer = std::make_shared<asio::steady_timer>(io);
    timer->expires_after(std::chrono::nanoseconds((t0 - SessionNow()).count()) + std::chrono::milliseconds(immediate ? 300 : 50));
    const std::uint64_t cmd = start_cmd;
    timer->async_wait([this, conn, timer, cmd, take, t0](boost::system::error_code) {
      json summary = AckSummary(cmd);
      if (!summary["missing"].empty() || !summary["late"].empty()) {
        Log("start_not_acked_before_t0", {{"take", take.id}, {"missing", summary["missing"]}, {"late", summary["late"]}});
      }
      conn->Send({{"ok", true}, {"take", take.id}, {"name", take.name}, {"output_dir", take.output_dir},
                  {"t0_ns", t0.ns()}, {"acks", summary}});
    });
  }

  void CtlStop(const std::shared_ptr<CtlConn>& conn, Duration lead) {
    if (lead < Duration(0) || lead > Seconds(10)) {
      return conn->Send(ErrorReply(MakeError(ErrorCode::kInvalidArgument, "lead_ms must be 0..10000")));
    }
    if (takes.state() != TakeState::kRecording) {
      return conn->Send(ErrorReply(takes.Stop(SessionTime::Invalid()).error()));
    }
    SessionTime t1 = SessionNow() + lead;
    if (t1 <= takes.current()->t0) t1 = takes.current()->t0 + Milliseconds(1);
    if (auto st = takes.Stop(t1); !st) return conn->Send(ErrorReply(st.error()));
    const TakeInfo take = *takes.current();
    stop_cmd = next_command++;
    command_take[stop_cmd] = take.id;
    acks.Expect(stop_cmd, "stop " + take.id, registry.ConnectedIds(), t1 + options.stop_ack_timeout);
    // Nodes asked to start but not connected now are still expected to stop (a node that
    // comes back in time gets the STOP with the take state and acks it).
    if (const auto* started = acks.Acks(start_cmd)) {
      for (const auto& [node, ack] : *started) acks.AddNode(stop_cmd, node);
    }
    for (const auto& node : acks.Missing(start_cmd)) acks.AddNode(stop_cmd, node);
    SendTrigger(proto::Trigger::ACTION_STOP, take.id, t1, stop_cmd);
    Broadcast(TakeCommandEnvelope(proto::TakeCommand::ACTION_STOP, stop_cmd, take, t1));
    SaveState();
    Log("take_stop_scheduled", {{"take", take.id}, {"t1_ns", t1.ns()}});
    StartFinishTimer(t1);
    stop_waiter = conn;
  }

  void StartFinishTimer(SessionTime t1) {
    finish_timer = std::make_unique<asio::steady_timer>(io);
    finish_timer->expires_after(std::chrono::nanoseconds(std::max<std::int64_t>((t1 - SessionNow()).count(), 0)) +
                                std::chrono::nanoseconds(options.stop_ack_timeout.count()));
    finish_timer->async_wait([this](boost::system::error_code ec) {
      if (!ec && takes.state() == TakeState::kStopping) FinishTake("stop ack timeout");
    });
  }

  void CtlAbort(const std::shared_ptr<CtlConn>& conn) {
    if (!takes.current()) return conn->Send(ErrorReply(takes.Abort().error()));
    const TakeInfo take = *takes.current();
    const std::uint64_t cmd = next_command++;
    command_take[cmd] = take.id;
    acks.Expect(cmd, "abort " + take.id, registry.ConnectedIds(), SessionNow() + Seconds(2));
    Broadcast(TakeCommandEnvelope(proto::TakeCommand::ACTION_ABORT, cmd, take, SessionTime::Invalid()));
    auto ended = takes.Abort();
    SaveState();
    Log("take_aborted", {{"take", take.id}});
    WriteManifest(*ended, "operator abort");
    conn->Send({{"ok", true}, {"take", TakeJson(*ended)}});
  }

  void FinishTake(const std::string& why) {
    if (finish_timer) finish_timer->cancel();
    auto ended = takes.Finish();
    if (!ended) return;
    SaveState();
    json summary = AckSummary(stop_cmd);  // before WriteManifest forgets the acks
    const std::string path = WriteManifest(*ended, why);
    Log("take_finished", {{"take", ended->id}, {"why", why}, {"manifest", path}, {"stop_acks", summary}});
    if (auto waiter = stop_waiter.lock()) {
      waiter->Send({{"ok", true}, {"take", TakeJson(*ended)}, {"manifest", path}, {"acks", summary}});
    }
  }

  std::string WriteManifest(const TakeInfo& take, const std::string& why) {
    json nodes = json::object();
    std::set<std::string> ids;
    for (std::uint64_t cmd : {arm_cmd, start_cmd, stop_cmd}) {
      if (const auto* a = acks.Acks(cmd)) for (const auto& [n, _] : *a) ids.insert(n);
      for (const auto& n : acks.Missing(cmd)) ids.insert(n);
    }
    for (const auto& id : ids) {
      json node = json::object();
      const char* names[] = {"arm", "start", "stop"};
      const std::uint64_t cmds[] = {arm_cmd, start_cmd, stop_cmd};
      json missing = json::array();
      for (int i = 0; i < 3; ++i) {
        const auto* a = acks.Acks(cmds[i]);
        if (a && a->count(id)) {
          node[names[i]] = AckJson(a->at(id));
        } else if (acks.Known(cmds[i])) {
          node[names[i]] = nullptr;
          missing.push_back(names[i]);
        }
      }
      node["missing_acks"] = missing;
      if (const auto* rec = registry.Find(id)) {
        node["connected_at_end"] = rec->connected;
        node["connections"] = rec->connections;
        if (rec->has_status) {
          node["clock_offset_ns"] = rec->status.clock_offset.count();
          node["clock_uncertainty_ns"] = rec->status.clock_uncertainty.count();
          node["clock_synced"] = rec->status.clock_synced;
        }
      }
      // Merge the node's own manifest when the server can see it (shared or copied disk).
      const auto node_manifest = std::filesystem::path(options.node_output_root) / take.output_dir / id / "manifest.json";
      std::ifstream in(node_manifest);
      if (in) {
        auto parsed = json::parse(in, nullptr, false);
        node["node_manifest"] = parsed.is_discarded() ? json("unreadable") : parsed;
      }
      nodes[id] = node;
    }
    json manifest = {{"version", 1}, {"session", options.session_name}, {"take", TakeJson(take)},
                     {"finished_because", why}, {"nodes", nodes}, {"events", take_events},
                     {"written", FormatIso8601(NowRealtime())}};
    const auto dir = std::filesystem::path(options.log_dir) / take.output_dir;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    const auto path = (dir / "session_manifest.json").string();
    const auto tmp = path + ".tmp";
    {
      std::ofstream out(tmp);
      out << manifest.dump(2) << '\n';
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) Log("manifest_write_error", {{"path", path}, {"error", ec.message()}});
    acks.Forget(arm_cmd);
    acks.Forget(start_cmd);
    acks.Forget(stop_cmd);
    return path;
  }

  // ---- preview relay -------------------------------------------------------------------------
  void CtlPreview(const std::shared_ptr<CtlConn>& conn, const std::string& camera, unsigned max_width) {
    std::string node_id, cam = camera;
    if (auto slash = camera.find('/'); slash != std::string::npos) {
      node_id = camera.substr(0, slash);
      cam = camera.substr(slash + 1);
    } else {
      for (const auto& n : registry.Snapshot()) {
        for (const auto& d : n.devices) if (d == cam && n.connected) node_id = n.node_id;
      }
    }
    auto it = conns.find(node_id);
    if (it == conns.end()) {
      return conn->Send(ErrorReply(MakeError(ErrorCode::kNotFound,
                                             "no connected node has camera '{}'", camera)));
    }
    const std::uint64_t id = next_preview++;
    proto::Envelope env;
    auto* req = env.mutable_preview_request();
    req->set_request_id(id);
    req->set_camera_id(cam);
    req->set_max_width(max_width);
    it->second->Send(env);
    auto timer = std::make_shared<asio::steady_timer>(io, std::chrono::seconds(3));
    previews[id] = {conn, timer};
    timer->async_wait([this, id](boost::system::error_code ec) {
      if (ec) return;
      auto p = previews.find(id);
      if (p == previews.end()) return;
      if (auto c = p->second.conn.lock()) {
        c->Send(ErrorReply(MakeError(ErrorCode::kTimeout, "node did not answer the preview request in 3 s")));
      }
      previews.erase(p);
    });
  }

  void OnPreviewReply(const proto::PreviewReply& reply) {
    auto p = previews.find(reply.request_id());
    if (p == previews.end()) return;
    p->second.timer->cancel();
    if (auto c = p->second.conn.lock()) {
      if (reply.has_error() && reply.jpeg().empty()) {
        c->Send(ErrorReply(proto::FromProtoError(reply.error())));
      } else {
        static const char* b64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        const std::string& d = reply.jpeg();
        std::string enc;
        enc.reserve((d.size() + 2) / 3 * 4);
        for (std::size_t i = 0; i < d.size(); i += 3) {
          std::uint32_t v = static_cast<std::uint8_t>(d[i]) << 16;
          if (i + 1 < d.size()) v |= static_cast<std::uint8_t>(d[i + 1]) << 8;
          if (i + 2 < d.size()) v |= static_cast<std::uint8_t>(d[i + 2]);
          enc += b64[(v >> 18) & 63];
          enc += b64[(v >> 12) & 63];
          enc += i + 1 < d.size() ? b64[(v >> 6) & 63] : '=';
          enc += i + 2 < d.size() ? b64[v & 63] : '=';
        }
        c->Send({{"ok", true}, {"camera", reply.camera_id()}, {"width", reply.width()},
                 {"height", reply.height()}, {"capture_time_ns", reply.capture_time_ns()},
                 {"jpeg_base64", enc}});
      }
    }
    previews.erase(p);
  }

  // ---- session state across restarts ----------------------------------------------------------
  // <log_dir>/<session>/session_state.json: the next take number and the active take with its
  // command ids, rewritten (temporary file + rename) at every take transition. A restarted
  // server reads it and carries on: numbering continues, and nodes that reconnect during an
  // active take are told its state (ARM/START/STOP with the original command ids).
  std::filesystem::path StatePath() const {
    return std::filesystem::path(options.log_dir) / options.session_name / "session_state.json";
  }

  void SaveState() {
    json j = {{"version", 1}, {"session", options.session_name}, {"next_take_number", takes.next_number()},
              {"next_command", next_command}, {"active_take", nullptr}};
    if (const auto& t = takes.current()) {
      j["active_take"] = {{"number", t->number}, {"id", t->id}, {"name", t->name}, {"output_dir", t->output_dir},
                          {"immediate", t->immediate}, {"state", TakeStateName(takes.state())},
                          {"t0_ns", t->t0.valid() ? json(t->t0.ns()) : json(nullptr)},
                          {"t1_ns", t->t1.valid() ? json(t->t1.ns()) : json(nullptr)},
                          {"arm_cmd", arm_cmd}, {"start_cmd", start_cmd}, {"stop_cmd", stop_cmd}};
    }
    const auto path = StatePath();
    const auto tmp = path.string() + ".tmp";
    {
      std::ofstream out(tmp);
      out << j.dump(2) << '\n';
      if (!out) {
        Log("state_write_error", {{"path", tmp}});
        return;
      }
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) Log("state_write_error", {{"path", path.string()}, {"error", ec.message()}});
  }

  /// Before the io thread runs. A missing file is a fresh session; an unreadable one is
  /// logged, kept as .bad, and the session starts idle.
  void LoadState() {
    const auto path = StatePath();
    std::ifstream in(path);
    if (!in) return;
    try {
      const json j = json::parse(in);
      std::optional<TakeInfo> take;
      TakeState state = TakeState::kIdle;
      const json& a = j.at("active_take");
      if (!a.is_null()) {
        TakeInfo t;
        t.number = a.at("number").get<std::uint32_t>();
        t.id = a.at("id").get<std::string>();
        t.name = a.at("name").get<std::string>();
        t.output_dir = a.at("output_dir").get<std::string>();
        t.immediate = a.at("immediate").get<bool>();
        if (!a.at("t0_ns").is_null()) t.t0 = SessionTime::FromNs(a.at("t0_ns").get<std::int64_t>());
        if (!a.at("t1_ns").is_null()) t.t1 = SessionTime::FromNs(a.at("t1_ns").get<std::int64_t>());
        const std::string name = a.at("state").get<std::string>();
        state = name == "armed" ? TakeState::kArmed : name == "recording" ? TakeState::kRecording
              : name == "stopping" ? TakeState::kStopping : TakeState::kIdle;
        take = t;
      }
      if (auto st = takes.Restore(j.at("next_take_number").get<std::uint32_t>(), take, state); !st) {
        throw std::runtime_error(st.error().message);
      }
      next_command = std::max(next_command, j.at("next_command").get<std::uint64_t>());
      if (take) {
        arm_cmd = a.at("arm_cmd").get<std::uint64_t>();
        start_cmd = a.at("start_cmd").get<std::uint64_t>();
        stop_cmd = a.at("stop_cmd").get<std::uint64_t>();
        const SessionTime now = SessionNow();
        // Nodes are added as they reconnect and are told the take (TellTakeState).
        for (std::uint64_t cmd : {arm_cmd, start_cmd, stop_cmd}) {
          if (cmd == 0) continue;
          acks.Expect(cmd, "resumed " + take->id, {}, now);
          command_take[cmd] = take->id;
        }
        if (state == TakeState::kStopping) StartFinishTimer(take->t1);
        Log("take_resumed_after_restart", {{"take", take->id}, {"state", TakeStateName(state)},
                                           {"t0_ns", take->t0.valid() ? json(take->t0.ns()) : json(nullptr)}});
      }
    } catch (const std::exception& e) {
      std::error_code ec;
      std::filesystem::rename(path, path.string() + ".bad", ec);
      Log("state_unreadable", {{"path", path.string()}, {"error", e.what()}, {"kept_as", path.string() + ".bad"}});
    }
  }

  // ---- heartbeat (watchdog) and reload ---------------------------------------------------------
  void Heartbeat() {
    last_heartbeat_ns.store(NowMonotonic().ns());
    std::size_t connected = 0;
    const auto nodes = registry.Snapshot();
    for (const auto& n : nodes) connected += n.connected ? 1 : 0;
    std::string line = fmt::format("session '{}': {}", options.session_name, TakeStateName(takes.state()));
    if (const auto& t = takes.current()) line += fmt::format(" take {}_{}", t->id, t->name);
    line += fmt::format(", {}/{} nodes connected, {} takes done", connected, nodes.size(), takes.finished().size());
    {
      std::lock_guard lock(status_mutex);
      status_line = std::move(line);
    }
    heartbeat_timer.expires_after(std::chrono::seconds(1));
    heartbeat_timer.async_wait([this](boost::system::error_code ec) {
      if (!ec) Heartbeat();
    });
  }

  Result<ReloadReport> ApplyReload(const ServerOptions& n) {
    ReloadReport report;
    std::vector<sockaddr_in> targets;
    for (const auto& t : n.trigger_targets) {
      SWIMCAP_ASSIGN_OR_RETURN(auto target, ParseTarget(t));
      targets.push_back(target);
    }
    auto ms = [](Duration d) { return std::to_string(d.count() / 1000000); };
    auto join = [](const std::vector<std::string>& v) { return fmt::format("[{}]", fmt::join(v, ", ")); };
    auto live = [&](bool changed, const std::string& key, const std::string& from, const std::string& to) {
      if (changed) report.applied.push_back(fmt::format("{} {} -> {}", key, from, to));
    };
    auto restart = [&](bool changed, const std::string& key, const std::string& from, const std::string& to) {
      if (changed) report.needs_restart.push_back(fmt::format("{} {} -> {}", key, from, to));
    };
    ServerOptions& o = options;
    live(o.trigger_targets != n.trigger_targets, "network.trigger_targets", join(o.trigger_targets), join(n.trigger_targets));
    live(o.trigger_repeats != n.trigger_repeats, "network.trigger_repeats", std::to_string(o.trigger_repeats),
         std::to_string(n.trigger_repeats));
    live(o.start_lead != n.start_lead, "trigger.start_lead_ms", ms(o.start_lead), ms(n.start_lead));
    live(o.stop_lead != n.stop_lead, "trigger.stop_lead_ms", ms(o.stop_lead), ms(n.stop_lead));
    live(o.stop_ack_timeout != n.stop_ack_timeout, "trigger.stop_ack_timeout_ms", ms(o.stop_ack_timeout),
         ms(n.stop_ack_timeout));
    // Never echo secrets into logs. The console's control client holds the token it started
    // with, so a new token waits for the restart too.
    restart(o.control_token != n.control_token, "control.token", "(old)", "(new)");
    restart(o.session_name != n.session_name, "session.name", o.session_name, n.session_name);
    restart(o.node_output_root != n.node_output_root, "session.node_output_root", o.node_output_root, n.node_output_root);
    restart(o.log_dir != n.log_dir, "session.log_dir", o.log_dir, n.log_dir);
    restart(o.first_take_number != n.first_take_number, "session.first_take_number",
            std::to_string(o.first_take_number), std::to_string(n.first_take_number));
    restart(o.bind_host != n.bind_host, "network.bind", o.bind_host, n.bind_host);
    restart(o.node_port != n.node_port, "network.node_port", std::to_string(o.node_port), std::to_string(n.node_port));
    restart(o.clock_port != n.clock_port, "network.clock_port", std::to_string(o.clock_port), std::to_string(n.clock_port));
    restart(o.control_host != n.control_host, "control.host", o.control_host, n.control_host);
    restart(o.control_port != n.control_port, "control.port", std::to_string(o.control_port), std::to_string(n.control_port));
    restart(o.key_id != n.key_id, "security.key_id", std::to_string(o.key_id), std::to_string(n.key_id));
    restart(o.key != n.key, "security.key", "(old)", "(new)");
    o.trigger_targets = n.trigger_targets;
    trigger_targets = std::move(targets);
    o.trigger_repeats = n.trigger_repeats;
    o.trigger_repeat_spacing = n.trigger_repeat_spacing;
    o.start_lead = n.start_lead;
    o.stop_lead = n.stop_lead;
    o.stop_ack_timeout = n.stop_ack_timeout;
    Log("config_reloaded", {{"applied", report.applied}, {"needs_restart", report.needs_restart}});
    return report;
  }

  // ---- state -----------------------------------------------------------------------------------
  ServerOptions options;
  asio::io_context io;
  tcp::acceptor node_acceptor;
  tcp::acceptor ctl_acceptor;
  std::thread io_thread;
  ClockResponder responder;
  clocksync::UdpSocket trigger_socket;
  std::vector<sockaddr_in> trigger_targets;
  proto::DatagramSigner trigger_signer;
  NodeRegistry registry;
  TakeStateMachine takes;
  AckTracker acks;
  std::map<std::string, std::shared_ptr<NodeConn>> conns;
  std::set<std::shared_ptr<NodeConn>> pending_conns;
  std::uint64_t next_command = 1;
  std::uint64_t arm_cmd = 0, start_cmd = 0, stop_cmd = 0;
  std::map<std::uint64_t, std::string> command_take;  ///< command id -> take id (acks with counts)
  std::weak_ptr<CtlConn> stop_waiter;
  std::unique_ptr<asio::steady_timer> finish_timer;
  std::vector<json> take_events;
  struct PendingPreview {
    std::weak_ptr<CtlConn> conn;
    std::shared_ptr<asio::steady_timer> timer;
  };
  std::map<std::uint64_t, PendingPreview> previews;
  std::uint64_t next_preview = 1;
  std::uint64_t triggers_sent = 0;
  std::uint64_t control_rejected = 0;
  /// node id -> device id -> the format its Hello announced first (the one it records).
  std::map<std::string, std::map<std::string, json>> device_formats;
  std::uint64_t hello_auth_rejected = 0;  ///< node Hellos refused: no, wrong or replayed MAC
  proto::Keyring keyring = MakeKeyring();  ///< what node Hellos are verified with
  std::ofstream log;
  std::mutex wait_mutex;
  std::condition_variable wait_cv;
  bool stopped = false;
  asio::steady_timer heartbeat_timer{io};
  std::atomic<std::int64_t> last_heartbeat_ns{0};
  mutable std::mutex status_mutex;
  std::string status_line;  // guarded by status_mutex
};

SessionServer::SessionServer(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
SessionServer::~SessionServer() { Stop(); }

Status SessionServer::Start() {
  Impl& s = *impl_;
  SWIMCAP_RETURN_IF_ERROR(s.options.Check());
  std::error_code fec;
  std::filesystem::create_directories(std::filesystem::path(s.options.log_dir) / s.options.session_name, fec);
  const auto log_path = std::filesystem::path(s.options.log_dir) / s.options.session_name / "session.jsonl";
  s.log.open(log_path, std::ios::app);
  if (!s.log) return MakeError(ErrorCode::kIo, "cannot open session log {}", log_path.string());
  for (const auto& t : s.options.trigger_targets) {
    SWIMCAP_ASSIGN_OR_RETURN(auto target, ParseTarget(t));
    s.trigger_targets.push_back(target);
  }
  SWIMCAP_ASSIGN_OR_RETURN(s.trigger_socket, clocksync::UdpSocket::Bind(s.options.bind_host, 0, {true, false, false}));
  auto listen = [&](tcp::acceptor& acceptor, const std::string& host, std::uint16_t port, const char* what) -> Status {
    boost::system::error_code ec;
    const auto address = asio::ip::make_address(host, ec);
    if (ec) return MakeError(ErrorCode::kInvalidArgument, "{} address '{}': {}", what, host, ec.message());
    tcp::endpoint ep(address, port);
    acceptor.open(ep.protocol(), ec);
    if (!ec) acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
    if (!ec) acceptor.bind(ep, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) return MakeError(ErrorCode::kUnavailable, "{} port {}:{}: {}", what, host, port, ec.message());
    return OkStatus();
  };
  SWIMCAP_RETURN_IF_ERROR(listen(s.node_acceptor, s.options.bind_host, s.options.node_port, "node"));
  SWIMCAP_RETURN_IF_ERROR(listen(s.ctl_acceptor, s.options.control_host, s.options.control_port, "control"));
  SWIMCAP_RETURN_IF_ERROR(s.responder.Start(s.options.bind_host, s.options.clock_port));
  s.LoadState();
  s.AcceptNodes();
  s.AcceptControl();
  s.Heartbeat();
  s.Log("server_started", {{"node_port", node_port()}, {"control_port", control_port()},
                           {"clock_port", clock_port()}, {"trigger_targets", s.options.trigger_targets}});
  s.io_thread = std::thread([&s] {
    auto guard = asio::make_work_guard(s.io);
    s.io.run();
  });
  return OkStatus();
}

void SessionServer::Stop() {
  Impl& s = *impl_;
  if (s.io_thread.joinable()) {
    asio::post(s.io, [&s] {
      boost::system::error_code ec;
      s.node_acceptor.close(ec);
      s.ctl_acceptor.close(ec);
      auto conns = s.conns;
      for (auto& [id, c] : conns) c->Close("server stopping");
      auto pending = s.pending_conns;
      for (auto& c : pending) c->Close("server stopping");
      s.heartbeat_timer.cancel();
      s.Log("server_stopped");
      s.io.stop();
    });
    s.io_thread.join();
  }
  s.responder.Stop();
  {
    std::lock_guard lock(s.wait_mutex);
    s.stopped = true;
  }
  s.wait_cv.notify_all();
}

void SessionServer::Wait() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  int sig = 0;
  sigwait(&set, &sig);
}

Result<ReloadReport> SessionServer::Reload(const ServerOptions& options) {
  Impl& s = *impl_;
  SWIMCAP_RETURN_IF_ERROR(options.Check());
  if (!s.io_thread.joinable()) return MakeError(ErrorCode::kState, "server is not running");
  auto done = std::make_shared<std::promise<Result<ReloadReport>>>();
  auto future = done->get_future();
  asio::post(s.io, [&s, options, done] { done->set_value(s.ApplyReload(options)); });
  if (future.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    return MakeError(ErrorCode::kTimeout, "the server's io thread did not take the reload within 10 s");
  }
  return future.get();
}

bool SessionServer::Healthy() const {
  const std::int64_t last = impl_->last_heartbeat_ns.load();
  // The heartbeat runs every second on the io thread; 5 s without one is a stuck loop.
  return last != 0 && NowMonotonic().ns() - last < Seconds(5).count() && impl_->io_thread.joinable();
}

std::string SessionServer::StatusLine() const {
  std::lock_guard lock(impl_->status_mutex);
  return impl_->status_line;
}

std::uint16_t SessionServer::node_port() const { return impl_->node_acceptor.local_endpoint().port(); }
std::uint16_t SessionServer::control_port() const { return impl_->ctl_acceptor.local_endpoint().port(); }
std::uint16_t SessionServer::clock_port() const { return impl_->responder.port(); }

}  // namespace swimcap::server

#include "client/session/node_session.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/recording/clock_mapping.h"
#include "capture/recording/take_recorder.h"
#include "client/session/observed_camera.h"
#include "client/session/take_stats.h"
#include "proto/datagram.h"
#include "proto/framing.h"
#include "proto/hello_auth.h"
#include "proto/messages.h"

namespace swimcap::session {
namespace {

// Hello/Device formats: proto enums are capture's plus one (0 is UNSPECIFIED on the wire).
static_assert(static_cast<int>(capture::PixelFormat::kDv) + 1 == proto::PIXEL_FORMAT_DV);
static_assert(static_cast<int>(capture::PixelFormat::kMono8) + 1 == proto::PIXEL_FORMAT_MONO8);
static_assert(static_cast<int>(capture::FieldOrder::kUnknown) + 1 == proto::FIELD_ORDER_UNKNOWN);
static_assert(static_cast<int>(capture::FieldOrder::kProgressive) + 1 == proto::FIELD_ORDER_PROGRESSIVE);

using capture::recording::TakeRecorder;

proto::Keyring RingOf(std::uint32_t id, const std::vector<std::uint8_t>& key) {
  proto::Keyring ring;
  (void)ring.Add(id, key);
  return ring;
}

void Note(const std::string& node, const std::string& text) {
  std::fprintf(stderr, "[%s %s] %s\n", FormatIso8601(NowRealtime()).c_str(), node.c_str(), text.c_str());
}

}  // namespace

Status NodeOptions::Check() const {
  if (!proto::IsValidNodeId(node_id)) {
    return MakeError(ErrorCode::kInvalidArgument, "node id '{}' must be 1..64 of [A-Za-z0-9._-]", node_id);
  }
  if (key.size() < proto::kMinKeyBytes) {
    return MakeError(ErrorCode::kInvalidArgument, "key must be at least {} bytes", proto::kMinKeyBytes);
  }
  if (cameras.empty()) return MakeError(ErrorCode::kInvalidArgument, "node '{}' has no cameras", node_id);
  std::set<std::string> ids;
  for (const auto& c : cameras) {
    if (!ids.insert(c.name).second) return MakeError(ErrorCode::kInvalidArgument, "camera name '{}' twice", c.name);
  }
  if (orphan_timeout < Milliseconds(100)) {
    return MakeError(ErrorCode::kInvalidArgument, "orphan_timeout must be >= 100 ms");
  }
  return clock.Check();
}

struct NodeSession::Impl {
  explicit Impl(NodeOptions o)
      : options(std::move(o)),
        clock(options.clock),
        sync(SyncOptions(options), &clock, options.key_id, options.key, options.node_id,
             RingOf(options.key_id, options.key)),
        mapping(clock::ClockMapping::Identity(), "clock_samples.csv"),
        trigger_verifier(RingOf(options.key_id, options.trigger_key.empty() ? options.key : options.trigger_key)) {}

  static clocksync::ClockSyncOptions SyncOptions(const NodeOptions& o) {
    auto s = o.sync;
    s.server_host = o.server_host;
    s.server_port = o.clock_port;
    return s;
  }

  struct Take {
    std::string id, name, output_dir, folder;
    std::uint64_t arm_cmd = 0, start_cmd = 0, stop_cmd = 0;
    std::unique_ptr<TakeRecorder> recorder;
    std::vector<FramesCsvTail> tails;  ///< per camera: committed frames.csv lines
    SessionTime t0, t1;
    SessionTime t0_scheduled;  ///< the server's T0 (t0 is later when the START was applied after it)
    /// Lost the server this take belongs to at this instant (invalid: it is with us). Cleared
    /// only when a server tells us this take again (a reconnect, or a restarted server that
    /// resumed it); a server that does not know the take leaves it running out.
    MonotonicTime orphan_since;
    bool started = false, stop_set = false, aborted = false;
    /// A START that came before this node's clock was synced (a node that just joined):
    /// applied as soon as the first clock-sync estimate exists, never with an unsynced map.
    std::optional<std::uint64_t> start_waiting_for_sync;
    SessionTime waiting_t0;
    std::string stop_reason;
    /// Every clock-sync exchange since the ARM (and those kept from before it), copied out of
    /// the client's ring as they come: the take's clock_samples.csv.
    std::vector<clocksync::RawExchange> exchanges;
    std::size_t next_exchange = 0;
    std::vector<std::size_t> recorded;   ///< indices into `cameras` of the recorder's cameras, in its order
    std::vector<std::string> left_out;   ///< cameras lost and not reopened at the ARM, with why
    int part = 1;  ///< 1 = the node folder, N >= 2 = <node folder>/partN (this process restarted mid-take)
    std::map<std::string, CommittedCounts> earlier;  ///< per camera, what earlier parts of this take hold
    nlohmann::json earlier_parts = nlohmann::json::array();
    /// Offset steps the clock sync detected during the take, with the local host-time window
    /// whose frames may carry session times off by the step (session.json "clock_steps").
    nlohmann::json clock_steps = nlohmann::json::array();
    nlohmann::json clock_steps_injected = nlohmann::json::array();  ///< by the test hook
  };
  struct Finished {
    std::string id;
    std::uint64_t stop_cmd = 0;
    bool ok = true;
    std::string error;
    std::optional<std::int64_t> first, last;
    std::vector<proto::CameraStatus> cameras;  ///< what each camera kept (STOP ack)
  };
  struct EarlyTrigger {
    proto::Trigger::Action action;
    SessionTime time;
    std::uint64_t sequence;
    MonotonicTime arrival_local;
  };

  // ---- sending --------------------------------------------------------------------------
  void Send(const proto::Envelope& env) {
    std::lock_guard lock(write_mu);
    if (fd < 0) return;
    (void)proto::WriteFrame(fd, env);
  }
  void SendAck(std::uint64_t cmd, bool ok, const std::string& error,
               std::optional<std::int64_t> first = std::nullopt,
               std::optional<std::int64_t> last = std::nullopt,
               const std::vector<proto::CameraStatus>* take_cameras = nullptr) {
    proto::Envelope env;
    auto* ack = env.mutable_take_ack();
    ack->set_command_id(cmd);
    ack->set_node_id(options.node_id);
    ack->set_ok(ok);
    if (!ok) *ack->mutable_error() = proto::ToProtoError(MakeError(ErrorCode::kState, "{}", error));
    if (first) ack->set_first_kept_frame_ns(*first);
    if (last) ack->set_last_kept_frame_ns(*last);
    if (take_cameras) for (const auto& c : *take_cameras) *ack->add_cameras() = c;
    Send(env);
  }

  SessionTime ToSession(MonotonicTime local) const { return mapping.ToSession(local).time; }
  SessionTime SessionNow() const { return ToSession(clock.Now()); }

  // ---- take handling (mu held) -------------------------------------------------------------
  void HandleCommand(const proto::TakeCommand& cmd, MonotonicTime arrival_local) {
    switch (cmd.action()) {
      case proto::TakeCommand::ACTION_ARM: return Arm(cmd);
      case proto::TakeCommand::ACTION_START:
        return Start(cmd.take_id(), SessionTime::FromNs(cmd.session_time_ns()), cmd.command_id(), arrival_local, false);
      case proto::TakeCommand::ACTION_STOP:
        return StopAt(cmd.take_id(), SessionTime::FromNs(cmd.session_time_ns()), cmd.command_id(), false, "stop");
      case proto::TakeCommand::ACTION_ABORT: return Abort(cmd);
      default: return SendAck(cmd.command_id(), false, "unknown take action");
    }
  }

  void Arm(const proto::TakeCommand& cmd) {
    if (take && take->id == cmd.take_id()) {  // re-told: after a reconnect or a server restart
      if (take->orphan_since.valid()) {
        Note(options.node_id, fmt::format("take {}: the server told this take again after {}; carrying on", take->id,
                                          FormatDuration(NowMonotonic() - take->orphan_since)));
        take->orphan_since = MonotonicTime::Invalid();
        rejoined_in_take++;
      }
      return SendAck(cmd.command_id(), true, "");
    }
    if (last_finished.id == cmd.take_id()) return SendAck(cmd.command_id(), true, "");
    if (take) {
      return SendAck(cmd.command_id(), false, fmt::format("take {} is still active on node {}", take->id, options.node_id));
    }
    auto t = std::make_unique<Take>();
    t->id = cmd.take_id();
    t->name = cmd.take_name();
    t->output_dir = cmd.output_dir();
    t->arm_cmd = cmd.command_id();
    const auto slash = t->output_dir.rfind('/');
    const std::string parent = slash == std::string::npos ? "" : t->output_dir.substr(0, slash);
    const std::string leaf = slash == std::string::npos ? t->output_dir : t->output_dir.substr(slash + 1);
    capture::recording::TakeOptions take_options;
    take_options.output_root = (std::filesystem::path(output_root) / parent).string();
    take_options.take = leaf;
    take_options.node = options.node_id;
    take_options.reserve_bytes = options.reserve_mib << 20;
    // Re-armed for a take an earlier process of this node was recording (restarted mid-take):
    // that part is closed as interrupted and this process records into <node>/partN.
    take_options.continue_in_parts = true;
    std::error_code ec;
    std::filesystem::create_directories(take_options.output_root, ec);
    // Cameras lost since the last take are reopened now (whatever their backoff says); one
    // that still cannot be opened stays out of this take and the others record.
    std::vector<capture::recording::TakeCamera> cams;
    std::vector<std::string> left_out;
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      if (!ReopenIfLost(i, true)) {
        left_out.push_back(fmt::format("{}: {}", cameras[i]->name(), reopen[i].last_error));
        continue;
      }
      t->recorded.push_back(i);
      capture::recording::TakeCamera tc;
      tc.name = cameras[i]->name();
      tc.camera = cameras[i].get();
      tc.options = options.cameras[i].recording;  // node config [recording] + per-camera overrides
      cams.push_back(tc);
      cameras[i]->BeginTake(&mapping);
    }
    if (cams.empty()) {
      const std::string why = fmt::format("no camera of node {} can record: {}", options.node_id,
                                          fmt::join(left_out, "; "));
      Note(options.node_id, "arm failed: " + why);
      return SendAck(cmd.command_id(), false, why);
    }
    t->left_out = left_out;
    for (const auto& l : left_out) Note(options.node_id, fmt::format("take {}: camera left out: {}", t->id, l));
    t->recorder = std::make_unique<TakeRecorder>(take_options, std::move(cams), &mapping);
    if (auto st = t->recorder->Arm(); !st) {
      Note(options.node_id, "arm failed: " + st.error().ToString());
      return SendAck(cmd.command_id(), false, st.error().message);
    }
    t->folder = t->recorder->folder();
    t->part = t->recorder->part();
    // What the ring holds from before the ARM: pre-roll for the refit.
    t->exchanges = sync.Exchanges(0, &t->next_exchange);
    for (const auto& p : t->recorder->earlier_parts()) {
      Note(options.node_id, fmt::format("take {}: part {} ({}) left by an earlier process: {}{}", t->id, p.number,
                                        p.folder, p.manifest.state, p.closed_now ? ", closed now as interrupted" : ""));
      for (const auto& mc : p.manifest.cameras) {
        auto& e = t->earlier[mc.name];
        e.written += mc.frames_written;
        e.damaged += mc.drops.damaged;
        e.device_gap += mc.drops.device;
        e.queue_full += mc.drops.queue_full;
      }
      t->earlier_parts.push_back({{"part", p.number}, {"folder", p.folder}, {"state", p.manifest.state},
                                  {"closed_as_interrupted", p.closed_now}});
    }
    for (const auto& cam : cameras) {
      t->tails.emplace_back((std::filesystem::path(t->folder) / (cam->name() + ".frames.csv")).string());
    }
    take = std::move(t);
    Note(options.node_id, fmt::format("armed take {} -> {}", take->id, take->folder));
    SendAck(cmd.command_id(), true, "");
    // Triggers that overtook the ARM (UDP is faster than TCP).
    auto early = early_triggers.find(take->id);
    if (early != early_triggers.end()) {
      auto list = early->second;
      early_triggers.erase(early);
      for (const auto& e : list) {
        if (e.action == proto::Trigger::ACTION_START) Start(take->id, e.time, e.sequence, e.arrival_local, true);
        if (e.action == proto::Trigger::ACTION_STOP) StopAt(take->id, e.time, e.sequence, true, "stop");
      }
    }
  }

  void Start(const std::string& take_id, SessionTime t0, std::uint64_t cmd, MonotonicTime arrival_local, bool from_udp) {
    if (!take || take->id != take_id) {
      if (last_finished.id == take_id) {
        if (!from_udp) SendAck(cmd, true, "");
        return;
      }
      if (from_udp) {
        early_triggers[take_id].push_back({proto::Trigger::ACTION_START, t0, cmd, arrival_local});
        return;
      }
      return SendAck(cmd, false, fmt::format("start for take {} which is not armed here", take_id));
    }
    if (take->started) {
      if (!from_udp) SendAck(cmd, true, "");
      return;
    }
    if (!sync.mapping().valid()) {
      if (!take->start_waiting_for_sync) {
        Note(options.node_id, fmt::format("take {}: start waits for the first clock sync", take->id));
      }
      take->start_waiting_for_sync = cmd;
      take->waiting_t0 = t0;
      return;  // acked when applied
    }
    take->start_waiting_for_sync.reset();
    // Frames the writers processed before the recorder's Start() are already gone (pre-roll):
    // a START applied after T0 keeps frames from the moment it is applied, and says so. It
    // can arrive after T0 (late join, immediate mode), or arrive in time and wait for this
    // node's lock while an ARM is still starting its cameras (the UDP START overtakes the
    // TCP ARM; a GigE camera can take longer than the 250 ms lead to start on a loaded
    // machine): taking only its arrival, the frames in between were cut without a line
    // (chaos camera-loss, 2 frames per sim camera of n3 once).
    const SessionTime arrival = ToSession(arrival_local);
    const SessionTime applied = SessionNow();
    const SessionTime effective = std::max(t0, applied);
    if (auto st = take->recorder->Start(effective); !st) {
      Note(options.node_id, "start failed: " + st.error().ToString());
      return SendAck(cmd, false, st.error().message);
    }
    take->started = true;
    take->start_cmd = cmd;
    take->t0 = effective;
    take->t0_scheduled = t0;
    for (auto& cam : cameras) cam->SetTakeStart(effective);
    counters.triggers_applied++;
    Note(options.node_id, fmt::format("take {} start at T0 {} via {} (arrived {} before T0{})", take->id, effective.ns(),
                                      from_udp ? "udp" : "tcp", FormatDuration(t0 - arrival),
                                      effective > t0 ? fmt::format("; applied {} after T0: frames kept from then on",
                                                                   FormatDuration(effective - t0))
                                                     : ""));
    SendAck(cmd, true, "");
  }

  void StopAt(const std::string& take_id, SessionTime t1, std::uint64_t cmd, bool from_udp, const std::string& why) {
    if (!take || take->id != take_id) {
      if (last_finished.id == take_id) {
        if (!from_udp) {
          SendAck(cmd, last_finished.ok, last_finished.error, last_finished.first, last_finished.last,
                  &last_finished.cameras);
        }
        return;
      }
      if (from_udp) {
        early_triggers[take_id].push_back({proto::Trigger::ACTION_STOP, t1, cmd, clock.Now()});
        return;
      }
      return SendAck(cmd, false, fmt::format("stop for take {} which is not active here", take_id));
    }
    if (take->stop_set) {
      if (cmd != 0) take->stop_cmd = cmd;
      return;  // acked when finished
    }
    if (!take->started) {
      // Never started (its START was lost): nothing kept; finish now.
      take->t0 = t1;
      (void)take->recorder->Start(t1);
    }
    for (auto& cam : cameras) cam->SetTakeStop(t1);
    if (auto st = take->recorder->Stop(t1); !st) {
      Note(options.node_id, "stop failed: " + st.error().ToString());
    }
    take->stop_set = true;
    take->stop_cmd = cmd;
    take->t1 = t1;
    take->stop_reason = why;
    if (cmd != 0) counters.triggers_applied++;
    Note(options.node_id, fmt::format("take {} stop at T1 {} ({}, via {})", take->id, t1.ns(), why, from_udp ? "udp" : "tcp"));
  }

  void Abort(const proto::TakeCommand& cmd) {
    if (!take || take->id != cmd.take_id()) return SendAck(cmd.command_id(), true, "");
    take->aborted = true;
    if (!take->stop_set) StopAt(take->id, SessionNow(), 0, false, "abort");
    FinishTake();
    SendAck(cmd.command_id(), true, "", last_finished.first, last_finished.last, &last_finished.cameras);
  }

  void PullExchanges() {
    auto fresh = sync.Exchanges(take->next_exchange, &take->next_exchange);
    take->exchanges.insert(take->exchanges.end(), fresh.begin(), fresh.end());
  }

  void CheckTake() {
    if (!take) return;
    PullExchanges();
    if (take->start_waiting_for_sync && !take->started && !take->stop_set && sync.mapping().valid()) {
      Start(take->id, take->waiting_t0, *take->start_waiting_for_sync, clock.Now(), false);
    }
    const SessionTime now = SessionNow();
    if (take->started && !take->stop_set && take->orphan_since.valid() &&
        NowMonotonic() - take->orphan_since > options.orphan_timeout) {
      StopAt(take->id, now, 0, false,
             connected ? fmt::format("server gone for {}: the server it reconnected to did not resume the take",
                                     FormatDuration(options.orphan_timeout))
                       : fmt::format("server gone for {}", FormatDuration(options.orphan_timeout)));
    }
    if (take->stop_set && (take->recorder->AllDone() || now > take->t1 + Seconds(2))) FinishTake();
  }

  void FinishTake() {
    auto result = take->recorder->Finish();
    Finished f;
    f.id = take->id;
    f.stop_cmd = take->stop_cmd;
    if (!result) {
      f.ok = false;
      f.error = result.error().message;
      Note(options.node_id, "finish failed: " + result.error().ToString());
    } else {
      for (std::size_t j = 0; j < result->cameras.size() && j < take->recorded.size(); ++j) {
        const std::size_t i = take->recorded[j];
        const auto& cam = result->cameras[j];
        // The take's own counts go into the STOP ack; the node's cumulative counts grow.
        // A take continued in a part folder: the ack counts every part of it (earlier ones from
        // their committed frames.csv lines).
        CommittedCounts before;
        if (auto it = take->earlier.find(cameras[i]->name()); it != take->earlier.end()) before = it->second;
        proto::CameraStatus c;
        c.set_camera_id(cameras[i]->name());
        c.set_fps(cameras[i]->counts().fps);
        c.set_frames_written(cam.frames_written + before.written);
        c.set_frames_captured(cameras[i]->counts().take_frames + before.received());
        c.mutable_drops()->set_device_gap(cam.drops.device + before.device_gap);
        c.mutable_drops()->set_queue_overflow(cam.drops.queue_full + before.queue_full);
        c.mutable_drops()->set_damaged(cam.drops.damaged + before.damaged);
        if (cam.failed) c.set_last_error(cam.error.substr(0, 4000));
        f.cameras.push_back(c);
        CommittedCounts done;
        done.written = cam.frames_written;
        done.damaged = cam.drops.damaged;
        done.device_gap = cam.drops.device;
        done.queue_full = cam.drops.queue_full;
        finished_counts[i] += done;
        if (cam.failed) record_errors[i] = cam.error;
        if (cam.failed) {
          f.ok = false;
          f.error = cam.error;
        }
        if (cam.first_session_ns != kInvalidTimeNs && (!f.first || cam.first_session_ns < *f.first)) f.first = cam.first_session_ns;
        if (cam.last_session_ns != kInvalidTimeNs && (!f.last || cam.last_session_ns > *f.last)) f.last = cam.last_session_ns;
      }
    }
    // Every raw clock-sync exchange of the take, for the processor's offline refit.
    PullExchanges();
    const auto& exchanges = take->exchanges;
    std::ofstream(std::filesystem::path(take->folder) / "clock_samples.csv") << clocksync::FormatClockSamplesCsv(exchanges);
    WriteClockTruth(exchanges);
    nlohmann::json session_info = {{"take", take->id}, {"node", options.node_id}, {"t0_ns", take->t0.ns()},
                                   {"t1_ns", take->t1.ns()}, {"stop_reason", take->stop_reason},
                                   {"aborted", take->aborted}, {"disconnects_during_take", disconnects_in_take},
                                   {"rejoined_during_take", rejoined_in_take}, {"part", take->part},
                                   {"earlier_parts", take->earlier_parts}, {"cameras_left_out", take->left_out},
                                   {"clock_steps", take->clock_steps},
                                   {"t0_scheduled_ns", take->t0_scheduled.valid() ? nlohmann::json(take->t0_scheduled.ns())
                                                                                  : nlohmann::json()},
                                   {"triggers", trigger_verifier.counters().ToString()}};
    if (!take->clock_steps_injected.empty()) session_info["clock_steps_injected"] = take->clock_steps_injected;
    std::ofstream(std::filesystem::path(take->folder) / "session.json") << session_info.dump(2) << '\n';
    Note(options.node_id, fmt::format("take {} finished ({}), {} clock samples saved", take->id,
                                      f.ok ? "ok" : f.error, exchanges.size()));
    counters.takes_finished++;
    last_finished = f;
    for (auto& cam : cameras) cam->EndTake();
    if (f.stop_cmd != 0) SendAck(f.stop_cmd, f.ok, f.error, f.first, f.last, &f.cameras);
    take.reset();
    disconnects_in_take = 0;
    rejoined_in_take = 0;
  }

  void WriteClockTruth(const std::vector<clocksync::RawExchange>& exchanges) {
    if (options.truth_dir.empty()) return;
    const MonotonicTime truth_now = NowMonotonic();
    const MonotonicTime local = clock.FromMonotonic(truth_now);
    const auto online = sync.mapping();
    std::vector<clock::SyncSample> samples;
    for (const auto& e : exchanges) samples.push_back(e.sample);
    const auto offline = clock::FitOffline(samples, options.sync.estimator);
    // Truth: session - local at `local` is (truth_now - local); its rate is -drift/(1+drift).
    const double true_drift_ppm = -options.clock.drift_ppm / (1 + options.clock.drift_ppm * 1e-6);
    nlohmann::json j = {
        {"node", options.node_id}, {"take", take->id},
        {"injected_offset_ns", options.clock.offset.count()}, {"injected_drift_ppm", options.clock.drift_ppm},
        {"injected_step_ns", clock.stepped().count()},
        {"true_session_minus_local_ns", (truth_now - local).count()},
        {"true_drift_ppm", true_drift_ppm},
        {"online", {{"session_minus_local_ns", (online.ToSession(local).ns() - local.ns())},
                    {"drift_ppm", online.DriftPpm()}, {"uncertainty_ns", online.uncertainty.count()},
                    {"samples", online.samples_used}}},
        {"offline", {{"session_minus_local_ns", offline.valid() ? json_int(offline.ToSession(local).ns() - local.ns()) : nlohmann::json()},
                     {"drift_ppm", offline.DriftPpm()}, {"uncertainty_ns", offline.uncertainty.count()},
                     {"samples", offline.samples_used}}}};
    std::ofstream(std::filesystem::path(options.truth_dir) / fmt::format("{}.{}.clock.json", options.node_id, take->id))
        << j.dump(2) << '\n';
  }
  static nlohmann::json json_int(std::int64_t v) { return nlohmann::json(v); }

  // ---- triggers (own thread) ----------------------------------------------------------------
  void TriggerLoop() {
    while (!stopping) {
      auto rx = trigger_socket.Receive(Milliseconds(100));
      if (!rx || !rx->has_value()) continue;
      const MonotonicTime arrival_local = clock.FromMonotonic((*rx)->received);
      std::optional<SessionTime> now;
      if (sync.mapping().valid()) now = SessionNow();
      auto verified = trigger_verifier.Verify((*rx)->data, now);
      std::lock_guard lock(mu);
      counters.trigger_verifier = trigger_verifier.counters();
      if (!verified) {
        Note(options.node_id, "trigger rejected: " + verified.error().message);
        continue;
      }
      if (!verified->payload.has_trigger()) continue;
      const auto& trigger = verified->payload.trigger();
      counters.triggers_accepted++;
      const SessionTime t = SessionTime::FromNs(trigger.session_time_ns());
      if (trigger.action() == proto::Trigger::ACTION_START) Start(trigger.take_id(), t, trigger.sequence(), arrival_local, true);
      if (trigger.action() == proto::Trigger::ACTION_STOP) StopAt(trigger.take_id(), t, trigger.sequence(), true, "stop");
    }
  }

  // ---- status and preview ---------------------------------------------------------------------
  void SendStatus() {
    proto::Envelope env;
    auto* r = env.mutable_status_report();
    r->set_node_id(options.node_id);
    {
      std::lock_guard lock(mu);
      proto::NodeState state = proto::NODE_STATE_IDLE;
      if (take) {
        state = take->stop_set ? proto::NODE_STATE_STOPPING
                : take->started ? proto::NODE_STATE_RECORDING : proto::NODE_STATE_ARMED;
        r->set_take_id(take->id);
      }
      r->set_state(state);
    }
    struct statvfs vfs{};
    if (::statvfs(output_root.c_str(), &vfs) == 0) r->set_disk_free_bytes(static_cast<std::uint64_t>(vfs.f_bavail) * vfs.f_frsize);
    const auto m = sync.mapping();
    r->set_clock_synced(m.valid());
    if (m.valid()) {
      const MonotonicTime local = clock.Now();
      r->set_clock_offset_ns(m.ToSession(local).ns() - local.ns());
      // At this instant: it grows while the node has no fresh clock-sync samples.
      r->set_clock_uncertainty_ns(std::min(m.UncertaintyAt(local), Seconds(3600)).count());
    }
    FillCameraStatus(*r);
    Send(env);
  }

  // Per camera, cumulative since the camera was opened (docs/protocol.md StatusReport):
  // captured/gaps/damaged live from the ObservedCamera; written and queue-full from what is
  // committed on disk (finished takes + the committed frames.csv lines of the current take);
  // queue_depth = frames of the current take not yet committed (writer queue + the
  // uncommitted sync interval).
  void FillCameraStatus(proto::StatusReport& r) {
    std::lock_guard lock(mu);
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      const ObservedCounts live = cameras[i]->counts();
      CommittedCounts disk = finished_counts[i];
      std::uint64_t backlog = 0;
      std::string error = live.last_error;
      if (take && i < take->tails.size()) {
        if (auto st = take->tails[i].Poll(); !st && error.empty()) error = st.error().message;
        const CommittedCounts& now = take->tails[i].counts();
        disk += now;
        if (take->started && live.take_frames > now.received()) backlog = live.take_frames - now.received();
      }
      if (error.empty()) error = record_errors[i];
      auto* c = r.add_cameras();
      c->set_camera_id(cameras[i]->name());
      c->set_fps(live.fps);
      c->set_frames_captured(live.frames_captured);
      c->set_frames_written(disk.written);
      c->mutable_drops()->set_device_gap(live.device_gaps);
      c->mutable_drops()->set_queue_overflow(disk.queue_full);
      c->mutable_drops()->set_damaged(live.damaged);
      // What the backlog can hold before frames are dropped: the writer queue plus the frames of
      // one uncommitted sync interval (+2 in flight). Beyond it drops are counted, so the depth
      // is reported up to the capacity (the validator's depth <= capacity holds).
      const auto& rec = options.cameras[i].recording;
      const capture::Format f = cameras[i]->format();
      const std::uint64_t per_interval =
          f.rate_den > 0 ? static_cast<std::uint64_t>(std::ceil(ToSeconds(rec.sync_interval) * f.rate_num / f.rate_den)) : 0;
      const std::uint64_t capacity = std::min<std::uint64_t>(rec.queue.max_frames + per_interval + 2, UINT32_MAX);
      c->set_queue_capacity(static_cast<std::uint32_t>(capacity));
      c->set_queue_depth(static_cast<std::uint32_t>(std::min(backlog, capacity)));
      c->set_last_error(error.substr(0, 4000));
      c->set_state(live.lost ? proto::CAMERA_STATE_LOST : proto::CAMERA_STATE_OK);
      c->set_reopens(live.reopens);
    }
  }

  // A lost camera (disconnected, control lost) is closed and opened again: between takes
  // with exponential backoff (1 s .. 30 s), and at every ARM (`now` = true) whatever the
  // backoff. True when the camera is usable. mu held.
  bool ReopenIfLost(std::size_t i, bool now) {
    if (!cameras[i]->lost()) return true;
    Reopen& r = reopen[i];
    const MonotonicTime t = NowMonotonic();
    if (!now && r.next.valid() && t < r.next) return false;
    r.attempts++;
    if (Status st = cameras[i]->Reopen(); !st) {
      r.last_error = st.error().message;
      r.backoff = r.backoff <= Duration(0) ? Seconds(1) : std::min<Duration>(r.backoff * 2, Seconds(30));
      r.next = t + r.backoff;
      Note(options.node_id, fmt::format("camera {} still lost (attempt {}, next in {}): {}", cameras[i]->name(),
                                        r.attempts, FormatDuration(r.backoff), r.last_error));
      return false;
    }
    Note(options.node_id, fmt::format("camera {} reopened after {} attempt(s)", cameras[i]->name(), r.attempts));
    r = Reopen{};
    return true;
  }

  // Preview JPEG of a raw frame: gray, RGB/BGR and YUV layouts are converted; MJPEG is
  // decoded (to scale it); DV is not decodable here (no DV decoder in the node).
  static Result<cv::Mat> FrameToBgr(capture::Frame& frame) {
    const int w = frame.format.width, h = frame.format.height;
    std::uint8_t* d = frame.data.data();
    cv::Mat out;
    switch (frame.format.pixel_format) {
      case capture::PixelFormat::kMono8: return cv::Mat(h, w, CV_8UC1, d).clone();
      case capture::PixelFormat::kBgr24: return cv::Mat(h, w, CV_8UC3, d).clone();
      case capture::PixelFormat::kRgb24: cv::cvtColor(cv::Mat(h, w, CV_8UC3, d), out, cv::COLOR_RGB2BGR); return out;
      case capture::PixelFormat::kYuv420p:
        cv::cvtColor(cv::Mat(h + h / 2, w, CV_8UC1, d), out, cv::COLOR_YUV2BGR_I420);
        return out;
      case capture::PixelFormat::kYuyv422: cv::cvtColor(cv::Mat(h, w, CV_8UC2, d), out, cv::COLOR_YUV2BGR_YUYV); return out;
      case capture::PixelFormat::kUyvy422: cv::cvtColor(cv::Mat(h, w, CV_8UC2, d), out, cv::COLOR_YUV2BGR_UYVY); return out;
      case capture::PixelFormat::kMjpeg:
        out = cv::imdecode(cv::Mat(1, static_cast<int>(frame.data.size()), CV_8UC1, d), cv::IMREAD_COLOR);
        if (out.empty()) return MakeError(ErrorCode::kInvalidArgument, "MJPEG frame does not decode");
        return out;
      case capture::PixelFormat::kDv: break;
    }
    return MakeError(ErrorCode::kUnsupported, "no preview for {} frames", capture::PixelFormatName(frame.format.pixel_format));
  }

  void HandlePreview(const proto::PreviewRequest& req) {
    proto::Envelope env;
    auto* reply = env.mutable_preview_reply();
    reply->set_request_id(req.request_id());
    reply->set_camera_id(req.camera_id());
    auto fail = [&](const Error& e) {
      *reply->mutable_error() = proto::ToProtoError(e);
      Send(env);
    };
    ObservedCamera* cam = nullptr;
    for (auto& c : cameras) if (c->name() == req.camera_id()) cam = c.get();
    if (!cam) return fail(MakeError(ErrorCode::kNotFound, "node {} has no camera '{}'", options.node_id, req.camera_id()));
    // At most 5 previews per second per camera: previews must never load a recording node.
    auto& last = last_preview[req.camera_id()];
    if (last.valid() && NowMonotonic() - last < Milliseconds(200)) {
      return fail(MakeError(ErrorCode::kResourceExhausted, "camera '{}': previews are limited to 5/s", req.camera_id()));
    }
    last = NowMonotonic();
    auto frame = cam->LastFrame();
    if (!frame) return fail(MakeError(ErrorCode::kUnavailable, "camera '{}' is not streaming (no take armed)", req.camera_id()));
    const bool raw = !capture::IsCompressed(frame->format.pixel_format);
    if (raw && frame->data.size() < capture::FrameBytes(frame->format)) {
      return fail(MakeError(ErrorCode::kInternal, "camera '{}': frame has {} bytes, {} needs {}", req.camera_id(),
                            frame->data.size(), frame->format.ToString(), capture::FrameBytes(frame->format)));
    }
    auto converted = FrameToBgr(*frame);
    if (!converted) return fail(converted.error().Context(fmt::format("camera '{}'", req.camera_id())));
    cv::Mat img = *converted;
    cv::Mat out = img;
    if (req.max_width() > 0 && static_cast<int>(req.max_width()) < img.cols) {
      const int w = static_cast<int>(req.max_width());
      cv::resize(img, out, cv::Size(w, std::max(1, img.rows * w / img.cols)), 0, 0, cv::INTER_AREA);
    }
    std::vector<std::uint8_t> jpeg;
    cv::imencode(".jpg", out, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});
    reply->set_jpeg(std::string(jpeg.begin(), jpeg.end()));
    reply->set_width(static_cast<std::uint32_t>(out.cols));
    reply->set_height(static_cast<std::uint32_t>(out.rows));
    reply->set_capture_time_ns(ToSession(frame->metadata.host_time).ns());
    Send(env);
  }

  // ---- connection ---------------------------------------------------------------------------
  Result<int> Connect() {
    SWIMCAP_ASSIGN_OR_RETURN(sockaddr_in addr, clocksync::ParseIpv4Endpoint(options.server_host, options.server_port, "server"));
    const int s = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (s < 0) return MakeError(ErrorCode::kIo, "socket: {}", std::strerror(errno));
    if (::connect(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 && errno != EINPROGRESS) {
      const int e = errno;
      ::close(s);
      return MakeError(ErrorCode::kUnavailable, "connect {}: {}", clocksync::FormatEndpoint(addr), std::strerror(e));
    }
    pollfd p{s, POLLOUT, 0};
    int err = 0;
    socklen_t len = sizeof err;
    if (::poll(&p, 1, 1000) != 1 || ::getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len) != 0 || err != 0) {
      ::close(s);
      return MakeError(ErrorCode::kUnavailable, "connect {}: {}", clocksync::FormatEndpoint(addr),
                       err ? std::strerror(err) : "timed out");
    }
    const int one = 1;
    ::setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // Notice a dead server within ~10 s even when idle (keepalive), and a stuck send.
    ::setsockopt(s, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
    int idle = 3, intvl = 2, cnt = 3;
    ::setsockopt(s, IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
    ::setsockopt(s, IPPROTO_TCP, TCP_KEEPINTVL, &intvl, sizeof intvl);
    ::setsockopt(s, IPPROTO_TCP, TCP_KEEPCNT, &cnt, sizeof cnt);
    return s;
  }

  proto::Envelope HelloEnvelope() const {
    proto::Envelope env;
    auto* h = env.mutable_hello();
    h->set_protocol_version(proto::kProtocolVersion);
    h->set_node_id(options.node_id);
    char host[256] = {};
    ::gethostname(host, sizeof host - 1);
    h->set_hostname(host);
    h->set_software_version("0.1.0");
    for (const auto& cam : cameras) {
      auto* d = h->add_devices();
      d->set_backend(cam->info().backend);
      d->set_id(cam->name());
      d->set_model(cam->info().model);
      d->set_vendor(cam->info().vendor);
      d->set_serial(cam->info().serial);
      // The negotiated format (what this take records), first; proto enums mirror capture's.
      const capture::Format fmt = cam->format();
      auto* f = d->add_formats();
      f->set_pixel_format(static_cast<proto::PixelFormat>(static_cast<int>(fmt.pixel_format) + 1));
      f->set_width(static_cast<std::uint32_t>(fmt.width));
      f->set_height(static_cast<std::uint32_t>(fmt.height));
      f->set_rate_num(static_cast<std::uint32_t>(fmt.rate_num));
      f->set_rate_den(static_cast<std::uint32_t>(fmt.rate_den));
      f->set_field_order(static_cast<proto::FieldOrder>(static_cast<int>(fmt.field_order) + 1));
    }
    return env;
  }

  /// One connected session; returns when the connection ends or `stop` is set.
  void Session(int s, const std::atomic<bool>& stop) {
    {
      std::lock_guard lock(write_mu);
      fd = s;
    }
    // The server speaks first: a HelloChallenge whose nonce our Hello signs (proto/hello_auth.h).
    proto::FrameDecoder decoder;
    bool hello_sent = false;
    const MonotonicTime challenge_deadline = NowMonotonic() + Seconds(5);
    bool hello_ok = false;
    std::vector<std::uint8_t> buf(65536);
    MonotonicTime next_status = NowMonotonic();
    while (!stop) {
      if (hello_ok && NowMonotonic() >= next_status) {
        SendStatus();
        next_status = NowMonotonic() + options.status_period;
      }
      Tick();
      if (!hello_sent && NowMonotonic() > challenge_deadline) {
        Note(options.node_id, "server sent no hello challenge within 5 s");
        break;
      }
      pollfd p{s, POLLIN, 0};
      const int r = ::poll(&p, 1, 50);
      if (r < 0 && errno != EINTR) break;
      if (r <= 0) continue;
      const ssize_t n = ::recv(s, buf.data(), buf.size(), 0);
      if (n == 0) {
        Note(options.node_id, "server closed the connection");
        break;
      }
      if (n < 0) {
        if (errno == EAGAIN || errno == EINTR) continue;
        Note(options.node_id, fmt::format("connection lost: {}", std::strerror(errno)));
        break;
      }
      const MonotonicTime arrival_local = clock.Now();
      if (auto st = decoder.Feed(buf.data(), static_cast<std::size_t>(n)); !st) {
        Note(options.node_id, "bad frame from server: " + st.error().message);
        break;
      }
      bool end = false;
      while (auto env = decoder.Next()) {
        if (auto st = proto::ValidateEnvelope(*env); !st) {
          Note(options.node_id, "invalid message from server: " + st.error().message);
          end = true;
          break;
        }
        if (env->has_hello_challenge()) {
          if (hello_sent) {
            Note(options.node_id, "server sent a second hello challenge");
            end = true;
            break;
          }
          proto::Envelope hello = HelloEnvelope();
          proto::SignHello(*hello.mutable_hello(), options.key_id, options.key, env->hello_challenge());
          Send(hello);
          hello_sent = true;
        } else if (env->has_hello_reply()) {
          if (!env->hello_reply().accepted()) {
            Note(options.node_id, "server refused hello: " + env->hello_reply().error().message());
            end = true;
            break;
          }
          if (options.output_root.empty()) output_root = env->hello_reply().config().output_root();
          hello_ok = true;
          std::lock_guard lock(mu);
          connected = true;
          counters.connects++;
          Note(options.node_id, fmt::format("connected to server (connection {})", counters.connects));
        } else if (env->has_take_command()) {
          std::lock_guard lock(mu);
          HandleCommand(env->take_command(), arrival_local);
        } else if (env->has_preview_request()) {
          HandlePreview(env->preview_request());
        } else if (env->has_error()) {
          Note(options.node_id, "server error: " + env->error().message());
        }
      }
      if (end) break;
    }
    {
      std::lock_guard lock(write_mu);
      ::close(fd);
      fd = -1;
    }
    std::lock_guard lock(mu);
    if (connected) {
      connected = false;
      disconnected_since = NowMonotonic();
      if (take) disconnects_in_take++;
    }
    if (take && !take->orphan_since.valid()) take->orphan_since = NowMonotonic();
  }

  // Every configured camera through the backend registry, as `swimcap-client record` does:
  // "" device = the backend's first device; Open(format) before anything else starts.
  Status OpenCameras() {
    for (const client::CameraConfig& c : options.cameras) {
      auto backend = capture::BackendRegistry::Instance().Create(c.backend);
      if (!backend) return backend.error().Context(fmt::format("camera '{}'", c.name));
      std::string device = c.device;
      if (device.empty()) {
        auto devices = (*backend)->Enumerate(c.options);
        if (!devices) return devices.error().Context(fmt::format("camera '{}': backend {}", c.name, c.backend));
        if (devices->empty()) {
          return MakeError(ErrorCode::kNotFound, "camera '{}': backend {} has no devices", c.name, c.backend);
        }
        device = devices->front().id;
      }
      auto camera = (*backend)->Create(device, c.options);
      if (!camera) return camera.error().Context(fmt::format("camera '{}'", c.name));
      if (Status st = (*camera)->Open(c.format); !st) {
        return st.error().Context(fmt::format("camera '{}': cannot open {}", c.name, c.format.ToString()));
      }
      cameras.push_back(std::make_unique<ObservedCamera>(c.name, std::move(*camera), &clock));
      backends.push_back(std::move(*backend));
      finished_counts.emplace_back();
      record_errors.emplace_back();
      reopen.emplace_back();
    }
    return OkStatus();
  }

  /// The clock-step test hook (NodeOptions::clock_step_file): the step applied, if any.
  std::optional<Duration> ApplyClockStepHook() {
    if (options.clock_step_file.empty()) return std::nullopt;
    std::error_code ec;
    if (!std::filesystem::exists(options.clock_step_file, ec)) return std::nullopt;
    std::string text;
    std::getline(std::ifstream(options.clock_step_file), text);
    std::filesystem::remove(options.clock_step_file, ec);
    const char* b = text.data();
    const char* e = text.data() + text.size();
    while (b < e && (*b == ' ' || *b == '+')) ++b;
    while (e > b && (e[-1] == ' ' || e[-1] == '\r')) --e;
    std::int64_t ms = 0;
    const auto [end, err] = std::from_chars(b, e, ms);
    if (err != std::errc() || end != e || ms == 0 || ms > 86400000 || ms < -86400000) {
      Note(options.node_id, fmt::format("test hook {}: '{}' is not a clock step in ms (e.g. +1000); ignored",
                                        options.clock_step_file, text));
      return std::nullopt;
    }
    if (auto st = clock.Step(Milliseconds(ms)); !st) {
      Note(options.node_id, fmt::format("test hook {}: {}", options.clock_step_file, st.error().message));
      return std::nullopt;
    }
    Note(options.node_id, fmt::format("test hook: node clock stepped by {:+} ms (now {:+} ms in all)", ms,
                                      clock.stepped().count() / 1000000));
    return Milliseconds(ms);
  }

  /// mu held. Logs the offset steps the clock sync detected since the last look and files
  /// those of the current take.
  void NoteClockSteps() {
    const std::uint64_t count = sync.counters().clock_steps;
    if (count == steps_noted) return;
    const auto steps = sync.steps();
    const std::size_t fresh = std::min<std::size_t>(count - steps_noted, steps.size());
    steps_noted = count;
    const auto now = sync.mapping();
    for (std::size_t i = steps.size() - fresh; i < steps.size(); ++i) {
      const auto& st = steps[i];
      Note(options.node_id,
           fmt::format("clock step detected by the clock sync: offset jumped by {} (beyond +-{}; uncertainty was "
                       "+-{}); estimate dropped and refitted from burst {}: {}; frames with local host times in "
                       "[{}, {}] ns may be off by up to {}",
                       FormatDuration(st.jump), FormatDuration(st.bound), FormatDuration(st.uncertainty_before),
                       st.burst, now.ToString(), st.doubt_from.ns(), st.doubt_to.ns(),
                       FormatDuration(st.jump < Duration(0) ? -st.jump : st.jump)));
      if (take) {
        take->clock_steps.push_back({{"jump_ns", st.jump.count()}, {"bound_ns", st.bound.count()},
                                     {"uncertainty_before_ns", st.uncertainty_before.count()},
                                     {"last_good_local_ns", st.last_good_local.ns()},
                                     {"detected_local_ns", st.detected_local.ns()},
                                     {"detected_session_ns", st.detected_session.ns()},
                                     {"doubt_from_local_ns", st.doubt_from.ns()},
                                     {"doubt_to_local_ns", st.doubt_to.ns()}});
      }
    }
  }

  void Tick() {
    last_tick_ns.store(NowMonotonic().ns());
    const auto hooked = ApplyClockStepHook();
    mapping.Update(sync.mapping());
    std::lock_guard lock(mu);
    if (hooked && take) {
      take->clock_steps_injected.push_back({{"step_ns", hooked->count()}, {"at_local_ns", clock.Now().ns()},
                                            {"at_true_monotonic_ns", NowMonotonic().ns()}});
    }
    NoteClockSteps();
    CheckTake();
    if (!take) {
      for (std::size_t i = 0; i < cameras.size(); ++i) (void)ReopenIfLost(i, false);
    }
  }

  NodeOptions options;
  clocksync::LocalClock clock;
  clocksync::ClockSyncClient sync;
  capture::recording::ClockSyncMapping mapping;
  std::vector<std::unique_ptr<capture::CameraBackend>> backends;  // outlive their cameras
  std::vector<std::unique_ptr<ObservedCamera>> cameras;            // options.cameras order
  std::vector<CommittedCounts> finished_counts;  ///< per camera, takes already finished (mu)
  std::vector<std::string> record_errors;        ///< per camera, last failed recording (mu)
  struct Reopen {
    MonotonicTime next = MonotonicTime::Invalid();  ///< no attempt before this (between takes)
    Duration backoff = Duration(0);
    std::uint64_t attempts = 0;  ///< since the camera was lost
    std::string last_error;
  };
  std::vector<Reopen> reopen;  ///< per camera (mu)
  clocksync::UdpSocket trigger_socket;
  proto::DatagramVerifier trigger_verifier;
  std::thread trigger_thread;
  std::atomic<bool> stopping{false};
  std::string output_root;

  std::mutex write_mu;
  int fd = -1;
  mutable std::mutex mu;
  bool connected = false;
  MonotonicTime disconnected_since = NowMonotonic();
  int disconnects_in_take = 0;
  int rejoined_in_take = 0;  ///< times a server told the active take again after losing it
  std::unique_ptr<Take> take;
  Finished last_finished;
  std::map<std::string, std::vector<EarlyTrigger>> early_triggers;
  std::map<std::string, MonotonicTime> last_preview;
  NodeCounters counters;
  std::atomic<std::int64_t> last_tick_ns{0};
  std::uint64_t steps_noted = 0;  ///< clock steps already logged (mu)
};

NodeSession::NodeSession(NodeOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

NodeSession::~NodeSession() {
  impl_->stopping = true;
  if (impl_->trigger_thread.joinable()) impl_->trigger_thread.join();
  impl_->sync.Stop();
  std::lock_guard lock(impl_->mu);
  if (impl_->take) {
    if (!impl_->take->stop_set) impl_->StopAt(impl_->take->id, impl_->SessionNow(), 0, false, "node shutting down");
    impl_->FinishTake();
  }
}

Status NodeSession::Start() {
  Impl& s = *impl_;
  SWIMCAP_RETURN_IF_ERROR(s.options.Check());
  s.output_root = s.options.output_root;
  SWIMCAP_RETURN_IF_ERROR(s.OpenCameras());
  if (!s.options.trigger_disabled) {
    SWIMCAP_ASSIGN_OR_RETURN(s.trigger_socket,
                             clocksync::UdpSocket::Bind(s.options.trigger_bind, s.options.trigger_port, {false, true, true}));
    s.trigger_thread = std::thread([&s] { s.TriggerLoop(); });
  }
  SWIMCAP_RETURN_IF_ERROR(s.sync.Start());
  return OkStatus();
}

void NodeSession::Run(const std::atomic<bool>& stop) {
  Impl& s = *impl_;
  Duration backoff = Milliseconds(200);
  while (!stop) {
    auto fd = s.Connect();
    if (fd) {
      backoff = Milliseconds(200);
      s.Session(*fd, stop);
      continue;
    }
    // Keep the take going while the server is away; retry with backoff forever.
    const MonotonicTime until = NowMonotonic() + backoff;
    while (!stop && NowMonotonic() < until) {
      s.Tick();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    backoff = std::min<Duration>(backoff * 2, Seconds(5));
  }
}

bool NodeSession::Healthy() const {
  const std::int64_t last = impl_->last_tick_ns.load();
  return last != 0 && NowMonotonic().ns() - last < Seconds(5).count();
}

std::string NodeSession::StatusLine() const {
  const Impl& s = *impl_;
  std::string line = fmt::format("node {}: ", s.options.node_id);
  {
    std::lock_guard lock(s.mu);
    line += s.connected ? fmt::format("connected to {}:{}", s.options.server_host, s.options.server_port)
                        : fmt::format("server {}:{} not connected, retrying", s.options.server_host,
                                      s.options.server_port);
    if (s.take) {
      line += fmt::format(", take {} {}", s.take->id,
                          s.take->stop_set ? "stopping" : s.take->started ? "recording" : "armed");
    } else {
      line += ", idle";
    }
  }
  const auto m = s.sync.mapping();
  if (m.valid()) {
    const MonotonicTime local = s.clock.Now();
    line += fmt::format(", clock offset {} +- {}", FormatDuration(m.ToSession(local) - SessionTime::FromNs(local.ns())),
                        FormatDuration(m.uncertainty));
  } else {
    line += ", clock not synced yet";
  }
  line += fmt::format(", {} camera(s)", s.cameras.size());
  return line;
}

Status NodeSession::OpenCamerasOnly() {
  Impl& s = *impl_;
  SWIMCAP_RETURN_IF_ERROR(s.options.Check());
  Status st = s.OpenCameras();
  for (auto& cam : s.cameras) cam->Close();
  s.cameras.clear();
  s.backends.clear();
  return st;
}

NodeCounters NodeSession::counters() const {
  std::lock_guard lock(impl_->mu);
  return impl_->counters;
}

}  // namespace swimcap::session

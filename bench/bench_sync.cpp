// bench_sync: how well a networked session puts every node on one timeline.
//
//  1. Clock-offset and drift estimation error of three nodes with injected clocks
//     (-37 ms/+40 ppm, +12 ms/-80 ppm, +250 ms/+65 ppm) against a real responder over
//     loopback UDP; online estimate vs the offline refit over all samples.
//  2. Start skew across nodes (max - min over nodes of where each node placed T0 on the
//     true timeline), scheduled mode (T0 = send + lead, nodes cut by mapped frame time)
//     vs immediate mode (nodes start when their receive thread handles the datagram, the
//     old system), unloaded and with a CPU hog on every core; ratio immediate/scheduled.
//  3. Control-plane cost: swimcap-server CPU and memory with 20 simulated nodes (hello,
//     1 Hz status, clock-sync bursts) relative to the same server idle, same run.
// All figures come from one run; absolute times on a shared machine wander, ratios less.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include "client/clocksync/clock_sync_client.h"
#include "client/clocksync/udp_socket.h"
#include "proto/datagram.h"
#include "proto/framing.h"
#include "proto/hello_auth.h"
#include "proto/messages.h"
#include "server/clock_responder.h"

using namespace swimcap;

namespace {

std::vector<std::uint8_t> kKey(32, 0x42);

proto::Keyring Ring() {
  proto::Keyring r;
  (void)r.Add(1, kKey);
  return r;
}

struct Node {
  std::unique_ptr<clocksync::LocalClock> clock;
  std::unique_ptr<clocksync::ClockSyncClient> sync;
  clocksync::UdpSocket trigger;
  std::unique_ptr<proto::DatagramVerifier> verifier;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct SkewResult {
  double median_us = 0, max_us = 0;
  double max_abs_error_us = 0;  ///< worst |placement - T0| of any node (not only the spread)
};

/// Sends `rounds` START triggers to every node; each node's receiver decides where it
/// places T0 on the true (CLOCK_MONOTONIC) timeline.
SkewResult MeasureSkew(std::vector<Node>& nodes, bool immediate, int rounds) {
  auto sender = clocksync::UdpSocket::Bind("127.0.0.1", 0, {});
  proto::DatagramSigner signer(1, kKey, "server", proto::DatagramSigner::InitialSequenceFromClock());
  std::vector<double> skews;
  double worst = 0;
  for (int r = 0; r < rounds; ++r) {
    const SessionTime send = SessionTime::FromNs(NowMonotonic().ns());
    const SessionTime t0 = immediate ? send : send + Milliseconds(30);
    proto::Trigger trigger;
    trigger.set_action(proto::Trigger::ACTION_START);
    trigger.set_take_id("bench");
    trigger.set_session_time_ns(t0.ns());
    trigger.set_sequence(static_cast<std::uint64_t>(r + 1));
    auto datagram = signer.SignTrigger(trigger, send);
    std::vector<std::thread> receivers;
    std::vector<double> placed(nodes.size(), 0);
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      receivers.emplace_back([&, i] {
        auto rx = nodes[i].trigger.Receive(Milliseconds(500));
        if (!rx || !rx->has_value()) return;
        auto v = nodes[i].verifier->Verify((*rx)->data, std::nullopt);
        const MonotonicTime handled = NowMonotonic();  // the old system's "start now"
        if (!v) return;
        const auto mapping = nodes[i].sync->mapping();
        const SessionTime node_t0 = SessionTime::FromNs(v->payload.trigger().session_time_ns());
        MonotonicTime true_start;
        if (immediate) {
          true_start = handled;
        } else {
          // Scheduled: frames are kept from mapped session time >= T0, i.e. from the
          // local instant ToLocal(T0); on the true timeline that is:
          true_start = nodes[i].clock->ToMonotonic(mapping.ToLocal(node_t0));
        }
        placed[i] = static_cast<double>(true_start.ns() - t0.ns()) * 1e-3;
      });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));  // receivers are waiting
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      (void)sender->SendTo(*datagram, *clocksync::ParseIpv4Endpoint("127.0.0.1", nodes[i].trigger.local_port()));
    }
    for (auto& t : receivers) t.join();
    const auto [mn, mx] = std::minmax_element(placed.begin(), placed.end());
    skews.push_back(*mx - *mn);
    for (double p : placed) worst = std::max(worst, std::abs(p));
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
  }
  return {Median(skews), *std::max_element(skews.begin(), skews.end()), worst};
}

struct Hog {
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  void Start(unsigned n) {
    for (unsigned i = 0; i < n; ++i) {
      threads.emplace_back([this] {
        volatile std::uint64_t x = 0;
        while (!stop) x = x + 1;
      });
    }
  }
  ~Hog() {
    stop = true;
    for (auto& t : threads) t.join();
  }
};

// ---- control-plane cost ------------------------------------------------------------------
struct ProcUsage {
  double cpu_s = 0;
  long rss_kb = 0;
};
ProcUsage ReadUsage(pid_t pid) {
  ProcUsage u;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  std::getline(stat, line);
  const auto close = line.rfind(')');
  std::istringstream rest(line.substr(close + 2));
  std::string field;
  std::vector<std::string> f;
  while (rest >> field) f.push_back(field);
  // fields after ")" start at state (3); utime is 14, stime 15.
  if (f.size() > 13) u.cpu_s = (std::stod(f[11]) + std::stod(f[12])) / static_cast<double>(sysconf(_SC_CLK_TCK));
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) u.rss_kb = std::stol(line.substr(6));
  }
  return u;
}

int ConnectTcp(std::uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  for (int i = 0; i < 50; ++i) {
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return fd;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::close(fd);
  return -1;
}

/// Simulated node: hello, 1 Hz status, and its own clock-sync client.
void SimNode(int index, std::uint16_t node_port, std::uint16_t clock_port, const std::atomic<bool>& stop,
             std::atomic<int>& accepted) {
  const int fd = ConnectTcp(node_port);
  if (fd < 0) return;
  // The server speaks first: a HelloChallenge whose nonce the Hello must be signed over.
  proto::FrameDecoder decoder;
  auto challenge = proto::ReadFrame(fd, decoder);
  if (!challenge || !challenge->has_hello_challenge()) {
    std::fprintf(stderr, "sim%d: no hello challenge from the server\n", index);
    ::close(fd);
    return;
  }
  proto::Envelope hello;
  auto* h = hello.mutable_hello();
  h->set_protocol_version(proto::kProtocolVersion);
  h->set_node_id("sim" + std::to_string(index));
  h->set_hostname("bench");
  proto::SignHello(*h, 1, kKey, challenge->hello_challenge());
  (void)proto::WriteFrame(fd, hello);
  auto reply = proto::ReadFrame(fd, decoder);
  if (!reply || !reply->has_hello_reply() || !reply->hello_reply().accepted()) {
    std::fprintf(stderr, "sim%d: hello refused\n", index);
    ::close(fd);
    return;
  }
  ++accepted;
  clocksync::LocalClock clock;
  clocksync::ClockSyncOptions o;
  o.server_port = clock_port;
  o.fast_bursts = 0;
  clocksync::ClockSyncClient sync(o, &clock, 1, kKey, "sim" + std::to_string(index), Ring());
  (void)sync.Start();
  while (!stop) {
    proto::Envelope st;
    auto* r = st.mutable_status_report();
    r->set_node_id("sim" + std::to_string(index));
    r->set_state(proto::NODE_STATE_IDLE);
    for (int c = 0; c < 2; ++c) {
      auto* cam = r->add_cameras();
      cam->set_camera_id("cam" + std::to_string(c));
      cam->set_fps(25);
    }
    (void)proto::WriteFrame(fd, st);
    for (int i = 0; i < 10 && !stop; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  sync.Stop();
  ::close(fd);
}

void ControlPlane(const std::string& server_exe) {
  if (!std::filesystem::exists(server_exe)) {
    std::printf("control plane: SKIP (%s not built)\n", server_exe.c_str());
    return;
  }
  const std::uint16_t node_port = 27700 + static_cast<std::uint16_t>(getpid() % 1000);
  const std::uint16_t clock_port = node_port + 1000, ctl_port = node_port + 2000;
  const auto dir = std::filesystem::temp_directory_path() / ("bench_sync." + std::to_string(getpid()));
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string np = std::to_string(node_port), cp = std::to_string(clock_port), tp = std::to_string(ctl_port);
    const std::string d = dir.string();
    execl(server_exe.c_str(), server_exe.c_str(), "--session", "bench", "--node-output-root", "/tmp",
          "--log-dir", d.c_str(), "--bind", "127.0.0.1", "--node-port", np.c_str(), "--clock-port", cp.c_str(),
          "--control-port", tp.c_str(), "--trigger-target", "127.0.0.1:9", "--key",
          "hex:4242424242424242424242424242424242424242424242424242424242424242", "--token",
          "bench-token-0123456789", static_cast<char*>(nullptr));
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double seconds = 6;
  const ProcUsage idle0 = ReadUsage(pid);
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const ProcUsage idle1 = ReadUsage(pid);
  std::atomic<bool> stop{false};
  std::vector<std::thread> nodes;
  std::atomic<int> accepted{0};
  for (int i = 0; i < 20; ++i) {
    nodes.emplace_back(SimNode, i, node_port, clock_port, std::cref(stop), std::ref(accepted));
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const ProcUsage busy0 = ReadUsage(pid);
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const ProcUsage busy1 = ReadUsage(pid);
  stop = true;
  for (auto& t : nodes) t.join();
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  const double idle_cpu = (idle1.cpu_s - idle0.cpu_s) / seconds * 100;
  const double busy_cpu = (busy1.cpu_s - busy0.cpu_s) / seconds * 100;
  std::printf("control plane, swimcap-server with %d/20 nodes accepted (status 1 Hz + 8-exchange clock bursts 1 Hz):\n",
              accepted.load());
  std::printf("  CPU %.2f %% of one core (idle baseline %.2f %%, +%.2f %%), RSS %ld kB (idle %ld kB, ratio %.2f)\n",
              busy_cpu, idle_cpu, busy_cpu - idle_cpu, busy1.rss_kb, idle1.rss_kb,
              idle1.rss_kb > 0 ? static_cast<double>(busy1.rss_kb) / static_cast<double>(idle1.rss_kb) : 0.0);
}

}  // namespace

int main(int, char** argv) {
  server::ClockResponder responder(1, kKey, Ring());
  if (!responder.Start("127.0.0.1", 0)) return 1;
  struct Spec { double offset_ms, drift_ppm; };
  const Spec specs[] = {{-37, 40}, {12, -80}, {250, 65}};
  std::vector<Node> nodes;
  for (int i = 0; i < 3; ++i) {
    Node n;
    n.clock = std::make_unique<clocksync::LocalClock>(clocksync::LocalClockOptions{
        Nanoseconds(static_cast<std::int64_t>(specs[i].offset_ms * 1e6)), specs[i].drift_ppm, MonotonicTime::Invalid()});
    clocksync::ClockSyncOptions o;
    o.server_port = responder.port();
    o.fast_bursts = 1000;
    o.fast_period = Milliseconds(250);
    n.sync = std::make_unique<clocksync::ClockSyncClient>(o, n.clock.get(), 1, kKey, "n" + std::to_string(i), Ring());
    n.trigger = std::move(*clocksync::UdpSocket::Bind("127.0.0.1", 0, {}));
    n.verifier = std::make_unique<proto::DatagramVerifier>(Ring());
    (void)n.sync->Start();
    nodes.push_back(std::move(n));
  }
  std::printf("bench_sync: 3 nodes, loopback UDP, clock sync 8-exchange bursts every 250 ms, 8 s\n");
  std::this_thread::sleep_for(std::chrono::seconds(8));

  std::printf("clock estimation (goal: offset <= 100 us, drift <= 2 ppm):\n");
  std::vector<double> off_err, drift_err, off_err_offline, drift_err_offline;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const MonotonicTime truth = NowMonotonic();
    const MonotonicTime local = nodes[i].clock->FromMonotonic(truth);
    const auto online = nodes[i].sync->mapping();
    std::vector<clock::SyncSample> samples;
    for (const auto& e : nodes[i].sync->Exchanges()) samples.push_back(e.sample);
    const auto offline = clock::FitOffline(samples);
    const double true_drift = -specs[i].drift_ppm / (1 + specs[i].drift_ppm * 1e-6);
    const double e_on = static_cast<double>(online.ToSession(local).ns() - truth.ns()) * 1e-3;
    const double e_off = static_cast<double>(offline.ToSession(local).ns() - truth.ns()) * 1e-3;
    off_err.push_back(std::abs(e_on));
    off_err_offline.push_back(std::abs(e_off));
    drift_err.push_back(std::abs(online.DriftPpm() - true_drift));
    drift_err_offline.push_back(std::abs(offline.DriftPpm() - true_drift));
    std::printf("  node %zu injected %+7.1f ms %+5.0f ppm: online offset err %+7.2f us drift err %+6.3f ppm "
                "(+- %.1f us) | offline %+7.2f us %+6.3f ppm (%zu samples)\n",
                i, specs[i].offset_ms, specs[i].drift_ppm, e_on, online.DriftPpm() - true_drift,
                ToMicroseconds(online.uncertainty), e_off, offline.DriftPpm() - true_drift, samples.size());
  }
  const double max_off = *std::max_element(off_err.begin(), off_err.end());
  const double max_drift = *std::max_element(drift_err.begin(), drift_err.end());
  std::printf("  max |offset err| online %.2f us (goal 100: %s), offline %.2f us; max |drift err| online %.3f ppm "
              "(goal 2: %s), offline %.3f ppm\n",
              max_off, max_off <= 100 ? "met" : "MISSED", *std::max_element(off_err_offline.begin(), off_err_offline.end()),
              max_drift, max_drift <= 2 ? "met" : "MISSED",
              *std::max_element(drift_err_offline.begin(), drift_err_offline.end()));

  const int rounds = 15;
  const auto sched = MeasureSkew(nodes, false, rounds);
  const auto immed = MeasureSkew(nodes, true, rounds);
  SkewResult sched_loaded, immed_loaded;
  {
    Hog hog;
    hog.Start(std::max(2u, std::thread::hardware_concurrency()) * 2);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    sched_loaded = MeasureSkew(nodes, false, rounds);
    immed_loaded = MeasureSkew(nodes, true, rounds);
  }
  std::printf("start skew across 3 nodes (max - min of T0 placement on the true timeline), %d starts each:\n", rounds);
  std::printf("  unloaded: scheduled median %.2f us (max %.2f) | immediate median %.2f us (max %.2f) | ratio immediate/scheduled %.1f\n",
              sched.median_us, sched.max_us, immed.median_us, immed.max_us,
              sched.median_us > 0 ? immed.median_us / sched.median_us : 0.0);
  std::printf("  CPU hog:  scheduled median %.2f us (max %.2f) | immediate median %.2f us (max %.2f) | ratio immediate/scheduled %.1f\n",
              sched_loaded.median_us, sched_loaded.max_us, immed_loaded.median_us, immed_loaded.max_us,
              sched_loaded.median_us > 0 ? immed_loaded.median_us / sched_loaded.median_us : 0.0);
  std::printf("  worst |T0 placement error| of any node: scheduled %.2f us (loaded %.2f) | immediate %.2f us (loaded %.2f)\n",
              sched.max_abs_error_us, sched_loaded.max_abs_error_us, immed.max_abs_error_us, immed_loaded.max_abs_error_us);
  std::printf("  goal scheduled <= 500 us: %s\n", std::max(sched.max_us, sched_loaded.max_us) <= 500 ? "met" : "MISSED");
  for (auto& n : nodes) n.sync->Stop();
  responder.Stop();

  const auto exe_dir = std::filesystem::path(argv[0]).parent_path();
  ControlPlane((exe_dir / ".." / "server" / "swimcap-server").string());
  return 0;
}

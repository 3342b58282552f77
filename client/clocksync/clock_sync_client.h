// The node side of clock sync (DESIGN.md "Time"): bursts of signed NTP-style exchanges
// with the server's responder over UDP, the lowest-RTT exchange of each burst fed to a
// clock::ClockEstimator (offset + drift over a sliding window, uncertainty bound), and
// the last `keep_exchanges` raw exchanges kept (a ring: memory stays flat however long the
// node runs). A take folder holds every exchange of its take (clock_samples.csv) for the
// processor's offline refit: the node copies them out while the take runs (Exchanges(from)
// with absolute indices, exchange_count() = all exchanges so far).
//
// t1 is read from the node's LocalClock right before sendto(); t4 is the kernel receive
// timestamp of the reply mapped through the same LocalClock. One background thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <deque>
#include <thread>
#include <vector>

#include "client/clocksync/local_clock.h"
#include "client/clocksync/udp_socket.h"
#include "common/clock/clock_sync.h"
#include "common/result.h"
#include "proto/datagram.h"

namespace swimcap::clocksync {

struct ClockSyncOptions {
  std::string server_host = "127.0.0.1";  ///< responder address (IPv4)
  std::uint16_t server_port = 7701;       ///< responder UDP port
  int burst_size = 8;                     ///< exchanges per burst (1..64)
  Duration burst_spacing = Milliseconds(2);  ///< between the exchanges of a burst
  Duration burst_period = Seconds(1);     ///< between bursts once synced
  /// The first `fast_bursts` bursts come every `fast_period` so a fresh node has an
  /// estimate within about a second.
  int fast_bursts = 5;
  Duration fast_period = Milliseconds(200);
  Duration reply_timeout = Milliseconds(200);
  clock::EstimatorOptions estimator;
  /// Raw exchanges kept in memory (oldest dropped first): 4096 = about 8.5 min at the
  /// default 8 per second, far more than a node copies out between two looks (50 ms).
  std::size_t keep_exchanges = 4096;
  /// Step detection: a burst whose best exchange puts the offset more than
  /// max(step_threshold, step_factor * (uncertainty + rtt/2)) away from what the current
  /// mapping predicts is a step of the local clock (or of the server's): the estimate is
  /// dropped and refitted from that burst on (fast bursts again), and the step recorded.
  Duration step_threshold = Milliseconds(20);
  double step_factor = 10;
  /// Widens each step's doubt window on both sides (ClockStep): the node's recorder picks
  /// up a new mapping at its next tick (50 ms), and frames wait in the writer queue.
  Duration step_doubt_margin = Milliseconds(300);

  Status Check() const;
};

struct ClockSyncCounters {
  std::uint64_t requests_sent = 0;
  std::uint64_t replies_accepted = 0;
  std::uint64_t replies_rejected = 0;   ///< failed verification or did not match a request
  std::uint64_t timeouts = 0;
  std::uint64_t bursts = 0;
  std::uint64_t kernel_timestamps = 0;  ///< replies stamped by the kernel
  std::uint64_t clock_steps = 0;        ///< offset steps detected (estimate reset each time)
};

/// A step of the offset seen by the clock sync (ClockSyncClient::steps()).
struct ClockStep {
  std::uint64_t burst = 0;       ///< the burst that saw it
  Duration jump{0};              ///< measured offset (session - local) minus the predicted one
  Duration bound{0};             ///< what |jump| exceeded
  Duration uncertainty_before{0};  ///< the mapping's stated uncertainty before the step
  MonotonicTime last_good_local;   ///< midpoint of the last exchange that agreed (local clock)
  SessionTime last_good_session;   ///< its server receive time
  MonotonicTime detected_local;    ///< midpoint of the exchange that saw the step (local clock)
  SessionTime detected_session;    ///< its server receive time
  /// Local readings in [doubt_from, doubt_to] may have been taken on either side of the step
  /// and mapped with the mapping of the other side: their session times can be off by up to
  /// |jump|. Readings outside it are mapped by the mapping of their own side. Between the
  /// two exchanges `E` = detected_session - last_good_session passed; a reading taken then
  /// lies in [min(last_good, detected - E), max(detected, last_good + E)] whichever the
  /// sign of the step, widened by step_doubt_margin.
  MonotonicTime doubt_from, doubt_to;
};

/// A raw exchange as saved in clock_samples.csv.
struct RawExchange {
  std::uint64_t sequence = 0;
  std::uint64_t burst = 0;
  clock::SyncSample sample;
  bool burst_best = false;  ///< the exchange the online estimator used for its burst
};

/// clock_samples.csv header and one line per exchange:
///   sequence,burst,t1_local_ns,t2_session_ns,t3_session_ns,t4_local_ns,rtt_ns,offset_ns,burst_best
std::string FormatClockSamplesCsv(const std::vector<RawExchange>& exchanges);
/// Parses the same (for the processor and tests); errors "<source>:<line>: <what>".
Result<std::vector<RawExchange>> ParseClockSamplesCsv(const std::string& text,
                                                      const std::string& source);

class ClockSyncClient {
 public:
  ClockSyncClient(ClockSyncOptions options, const LocalClock* clock, std::uint32_t key_id,
                  std::vector<std::uint8_t> key, std::string node_id, proto::Keyring keyring);
  ~ClockSyncClient();
  ClockSyncClient(const ClockSyncClient&) = delete;
  ClockSyncClient& operator=(const ClockSyncClient&) = delete;

  /// Opens the socket and starts the exchange thread.
  Status Start();
  void Stop();

  /// The current local -> session mapping (invalid until the first good burst).
  clock::ClockMapping mapping() const;
  /// Session time now per the current mapping, nullopt before the first estimate.
  std::optional<SessionTime> SessionNow() const;
  /// The kept exchanges with absolute index >= `from_index` (index 0 = the first exchange
  /// this client made), in order; older ones than first_kept_index() are gone. `next_index`
  /// (if given) gets the index after the last one returned, read under the same lock.
  std::vector<RawExchange> Exchanges(std::size_t from_index = 0, std::size_t* next_index = nullptr) const;
  /// All exchanges so far (the absolute index the next one gets).
  std::size_t exchange_count() const;
  /// Absolute index of the oldest exchange still kept.
  std::size_t first_kept_index() const;
  ClockSyncCounters counters() const;
  /// Offset steps detected so far, oldest first (the last kMaxSteps; counters().clock_steps
  /// counts them all).
  std::vector<ClockStep> steps() const;
  static constexpr std::size_t kMaxSteps = 256;

  /// Runs one burst synchronously (tests; also what the thread does). Returns false when
  /// no exchange of the burst succeeded.
  bool RunBurst();

 private:
  void Loop();
  static std::size_t best_index(const std::vector<RawExchange>& raw);
  /// mutex_ held. Compares the burst's best exchange with the current estimate.
  void DetectStep(const clock::SyncSample& best, std::uint64_t burst_id);

  ClockSyncOptions options_;
  const LocalClock* clock_;
  proto::DatagramSigner signer_;
  proto::DatagramVerifier verifier_;
  sockaddr_in server_{};
  UdpSocket socket_;
  std::uint64_t next_request_ = 1;
  std::uint64_t burst_number_ = 0;

  mutable std::mutex mutex_;
  clock::ClockEstimator estimator_;
  std::deque<RawExchange> exchanges_;  ///< at most options_.keep_exchanges
  std::size_t first_kept_ = 0;         ///< absolute index of exchanges_.front()
  ClockSyncCounters counters_;
  std::optional<clock::SyncSample> last_good_;  ///< best exchange of the last burst the estimate took
  std::deque<ClockStep> steps_;
  std::atomic<bool> resync_{false};    ///< a step was seen: fast bursts again

  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace swimcap::clocksync

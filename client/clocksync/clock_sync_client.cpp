#include "client/clocksync/clock_sync_client.h"

#include <algorithm>
#include <charconv>
#include <sstream>

#include <fmt/format.h>

namespace swimcap::clocksync {

Status ClockSyncOptions::Check() const {
  if (burst_size < 1 || burst_size > 64) {
    return MakeError(ErrorCode::kInvalidArgument, "clock_sync.burst_size {} must be 1..64",
                     burst_size);
  }
  if (burst_period < Milliseconds(10) || fast_period < Milliseconds(10)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "clock_sync.burst_period and fast_period must be >= 10 ms");
  }
  if (reply_timeout <= Duration(0) || burst_spacing < Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "clock_sync.reply_timeout must be > 0 and burst_spacing >= 0");
  }
  if (server_port == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "clock_sync.server_port must be set");
  }
  if (step_threshold <= Duration(0) || !(step_factor >= 1) || step_doubt_margin < Duration(0)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "clock_sync.step_threshold must be > 0, step_factor >= 1 and step_doubt_margin >= 0");
  }
  if (keep_exchanges < 64) {
    return MakeError(ErrorCode::kInvalidArgument, "clock_sync.keep_exchanges {} must be >= 64", keep_exchanges);
  }
  return estimator.Check();
}

std::string FormatClockSamplesCsv(const std::vector<RawExchange>& exchanges) {
  std::string out =
      "sequence,burst,t1_local_ns,t2_session_ns,t3_session_ns,t4_local_ns,rtt_ns,offset_ns,"
      "burst_best\n";
  for (const auto& e : exchanges) {
    out += fmt::format("{},{},{},{},{},{},{},{},{}\n", e.sequence, e.burst, e.sample.t1.ns(),
                       e.sample.t2.ns(), e.sample.t3.ns(), e.sample.t4.ns(),
                       e.sample.Rtt().count(), e.sample.Offset().count(), e.burst_best ? 1 : 0);
  }
  return out;
}

Result<std::vector<RawExchange>> ParseClockSamplesCsv(const std::string& text,
                                                      const std::string& source) {
  std::vector<RawExchange> out;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1) {
      if (line.rfind("sequence,burst,t1_local_ns", 0) != 0) {
        return MakeError(ErrorCode::kInvalidArgument, "{}:1: not a clock_samples.csv header",
                         source);
      }
      continue;
    }
    if (line.empty()) continue;
    std::int64_t v[9];
    const char* p = line.data();
    const char* end = line.data() + line.size();
    for (int i = 0; i < 9; ++i) {
      auto [next, ec] = std::from_chars(p, end, v[i]);
      if (ec != std::errc()) {
        return MakeError(ErrorCode::kInvalidArgument, "{}:{}: column {} is not an integer",
                         source, line_no, i + 1);
      }
      p = next;
      if (i < 8) {
        if (p == end || *p != ',') {
          return MakeError(ErrorCode::kInvalidArgument, "{}:{}: expected 9 columns", source,
                           line_no);
        }
        ++p;
      }
    }
    if (p != end) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}: trailing characters", source,
                       line_no);
    }
    if (v[0] < 0 || v[1] < 0) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}: {} {} is negative", source, line_no,
                       v[0] < 0 ? "sequence" : "burst", v[0] < 0 ? v[0] : v[1]);
    }
    RawExchange e;
    e.sequence = static_cast<std::uint64_t>(v[0]);
    e.burst = static_cast<std::uint64_t>(v[1]);
    e.sample = {MonotonicTime::FromNs(v[2]), SessionTime::FromNs(v[3]), SessionTime::FromNs(v[4]),
                MonotonicTime::FromNs(v[5])};
    e.burst_best = v[8] != 0;
    out.push_back(e);
  }
  return out;
}

ClockSyncClient::ClockSyncClient(ClockSyncOptions options, const LocalClock* clock,
                                 std::uint32_t key_id, std::vector<std::uint8_t> key,
                                 std::string node_id, proto::Keyring keyring)
    : options_(std::move(options)),
      clock_(clock),
      signer_(key_id, std::move(key), std::move(node_id),
              proto::DatagramSigner::InitialSequenceFromClock()),
      verifier_(std::move(keyring)),
      estimator_(options_.estimator) {}

ClockSyncClient::~ClockSyncClient() { Stop(); }

Status ClockSyncClient::Start() {
  SWIMCAP_RETURN_IF_ERROR(options_.Check());
  SWIMCAP_ASSIGN_OR_RETURN(server_, ParseIpv4Endpoint(options_.server_host, options_.server_port,
                                                      "clock_sync server"));
  SWIMCAP_ASSIGN_OR_RETURN(socket_, UdpSocket::Bind("0.0.0.0", 0, UdpSocket::Options{}));
  stop_ = false;
  thread_ = std::thread([this] { Loop(); });
  return OkStatus();
}

void ClockSyncClient::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

clock::ClockMapping ClockSyncClient::mapping() const {
  std::lock_guard lock(mutex_);
  return estimator_.mapping();
}

std::optional<SessionTime> ClockSyncClient::SessionNow() const {
  const auto m = mapping();
  if (!m.valid()) return std::nullopt;
  return m.ToSession(clock_->Now());
}

std::vector<RawExchange> ClockSyncClient::Exchanges(std::size_t from_index, std::size_t* next_index) const {
  std::lock_guard lock(mutex_);
  if (next_index) *next_index = first_kept_ + exchanges_.size();
  const std::size_t skip = from_index > first_kept_ ? from_index - first_kept_ : 0;
  if (skip >= exchanges_.size()) return {};
  return {exchanges_.begin() + static_cast<std::ptrdiff_t>(skip), exchanges_.end()};
}

std::size_t ClockSyncClient::exchange_count() const {
  std::lock_guard lock(mutex_);
  return first_kept_ + exchanges_.size();
}

std::size_t ClockSyncClient::first_kept_index() const {
  std::lock_guard lock(mutex_);
  return first_kept_;
}

ClockSyncCounters ClockSyncClient::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

bool ClockSyncClient::RunBurst() {
  if (!socket_.is_open()) {
    auto s = UdpSocket::Bind("0.0.0.0", 0, UdpSocket::Options{});
    if (!s) return false;
    socket_ = std::move(*s);
    auto addr = ParseIpv4Endpoint(options_.server_host, options_.server_port, "clock_sync server");
    if (!addr) return false;
    server_ = *addr;
  }
  std::vector<clock::SyncSample> burst;
  std::vector<RawExchange> raw;
  ClockSyncCounters delta;
  const std::uint64_t burst_id = ++burst_number_;
  for (int i = 0; i < options_.burst_size && !stop_; ++i) {
    if (i > 0 && options_.burst_spacing.count() > 0) {
      std::this_thread::sleep_for(options_.burst_spacing);
    }
    const std::optional<SessionTime> now_session = SessionNow();
    proto::ClockSyncRequest request;
    request.set_sequence(next_request_++);
    const MonotonicTime t1 = clock_->Now();
    request.set_t1_ns(t1.ns());
    auto datagram = signer_.SignClockSyncRequest(request, now_session);
    if (!datagram) continue;
    if (!socket_.SendTo(*datagram, server_)) continue;
    delta.requests_sent++;
    // Wait for the matching reply; anything else (an old, late reply) is skipped.
    const MonotonicTime deadline = NowMonotonic() + options_.reply_timeout;
    bool done = false;
    while (!done && !stop_) {
      const Duration left = deadline - NowMonotonic();
      if (left <= Duration(0)) break;
      auto received = socket_.Receive(left);
      if (!received || !received->has_value()) continue;
      const ReceivedDatagram& rx = **received;
      const MonotonicTime t4 = clock_->FromMonotonic(rx.received);
      auto verified = verifier_.Verify(rx.data, now_session);
      if (!verified || !verified->payload.has_clock_sync_reply()) {
        delta.replies_rejected++;
        continue;
      }
      const auto& reply = verified->payload.clock_sync_reply();
      if (reply.sequence() != request.sequence() || reply.t1_ns() != t1.ns()) {
        delta.replies_rejected++;  // a late reply to an earlier request
        continue;
      }
      clock::SyncSample sample{t1, SessionTime::FromNs(reply.t2_ns()),
                               SessionTime::FromNs(reply.t3_ns()), t4};
      if (!sample.Plausible()) {
        delta.replies_rejected++;
        done = true;
        break;
      }
      delta.replies_accepted++;
      if (rx.kernel_timestamp) delta.kernel_timestamps++;
      burst.push_back(sample);
      raw.push_back(RawExchange{request.sequence(), burst_id, sample, false});
      done = true;
    }
    if (!done) delta.timeouts++;
  }
  // Mark the burst's best (lowest RTT) exchange: the one the estimator keeps.
  if (!raw.empty()) raw[best_index(raw)].burst_best = true;
  std::lock_guard lock(mutex_);
  if (!raw.empty()) DetectStep(raw[best_index(raw)].sample, burst_id);
  counters_.requests_sent += delta.requests_sent;
  counters_.replies_accepted += delta.replies_accepted;
  counters_.replies_rejected += delta.replies_rejected;
  counters_.timeouts += delta.timeouts;
  counters_.kernel_timestamps += delta.kernel_timestamps;
  counters_.bursts++;
  exchanges_.insert(exchanges_.end(), raw.begin(), raw.end());
  while (exchanges_.size() > options_.keep_exchanges) {
    exchanges_.pop_front();
    ++first_kept_;
  }
  if (burst.empty()) return false;
  if (!estimator_.AddBurst(burst)) return false;
  last_good_ = raw[best_index(raw)].sample;
  return true;
}

std::size_t ClockSyncClient::best_index(const std::vector<RawExchange>& raw) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < raw.size(); ++i) {
    if (raw[i].sample.Rtt() < raw[best].sample.Rtt()) best = i;
  }
  return best;
}

void ClockSyncClient::DetectStep(const clock::SyncSample& best, std::uint64_t burst_id) {
  const clock::ClockMapping m = estimator_.mapping();
  if (!m.valid() || !last_good_ || !best.Plausible()) return;
  const MonotonicTime mid = best.Midpoint();
  const Duration predicted(m.ToSession(mid).ns() - mid.ns());
  const Duration jump = best.Offset() - predicted;
  const auto scaled = static_cast<std::int64_t>(
      options_.step_factor * static_cast<double>((m.UncertaintyAt(mid) + best.Rtt() / 2).count()));
  const Duration bound = std::max(options_.step_threshold, Nanoseconds(scaled));
  if (jump <= bound && jump >= -bound) return;
  ClockStep step;
  step.burst = burst_id;
  step.jump = jump;
  step.bound = bound;
  step.uncertainty_before = m.UncertaintyAt(mid);
  step.last_good_local = last_good_->Midpoint();
  step.last_good_session = last_good_->t2;
  step.detected_local = mid;
  step.detected_session = best.t2;
  const Duration elapsed = step.detected_session - step.last_good_session;
  step.doubt_from = std::min(step.last_good_local, step.detected_local - elapsed) - options_.step_doubt_margin;
  step.doubt_to = std::max(step.detected_local, step.last_good_local + elapsed) + options_.step_doubt_margin;
  steps_.push_back(step);
  if (steps_.size() > kMaxSteps) steps_.pop_front();
  counters_.clock_steps++;
  // Everything fitted so far describes the clock before the step: start over from this burst.
  estimator_ = clock::ClockEstimator(options_.estimator);
  last_good_.reset();
  resync_ = true;
}

std::vector<ClockStep> ClockSyncClient::steps() const {
  std::lock_guard lock(mutex_);
  return {steps_.begin(), steps_.end()};
}

void ClockSyncClient::Loop() {
  int bursts = 0;
  while (!stop_) {
    RunBurst();
    ++bursts;
    if (resync_.exchange(false)) bursts = 1;  // a fresh estimate after a step: fast bursts again
    const Duration period = bursts < options_.fast_bursts ? options_.fast_period
                                                          : options_.burst_period;
    const MonotonicTime next = NowMonotonic() + period;
    while (!stop_ && NowMonotonic() < next) {
      std::this_thread::sleep_for(std::min<Duration>(next - NowMonotonic(), Milliseconds(20)));
    }
  }
}

}  // namespace swimcap::clocksync

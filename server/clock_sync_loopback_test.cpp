// Clock sync between a real responder and a real client over loopback UDP, with the
// client's local clock given an injected offset and drift: the estimate must recover them
// (true session time is CLOCK_MONOTONIC, the same physical clock both sides read).
#include <gtest/gtest.h>

#include <thread>

#include "client/clocksync/clock_sync_client.h"
#include "server/clock_responder.h"

namespace swimcap {
namespace {

std::vector<std::uint8_t> Key(char c) { return std::vector<std::uint8_t>(32, static_cast<std::uint8_t>(c)); }

proto::Keyring Ring(char c) {
  proto::Keyring ring;
  EXPECT_TRUE(ring.Add(1, Key(c)).ok());
  return ring;
}

clocksync::ClockSyncOptions Options(std::uint16_t port) {
  clocksync::ClockSyncOptions o;
  o.server_host = "127.0.0.1";
  o.server_port = port;
  o.burst_size = 6;
  o.burst_spacing = Microseconds(500);
  o.reply_timeout = Milliseconds(100);
  o.estimator.min_drift_span = Seconds(1);
  return o;
}

/// |mapped session time - true session time| at the local clock's current reading.
Duration MappingError(const clocksync::ClockSyncClient& client, const clocksync::LocalClock& clock) {
  const MonotonicTime truth = NowMonotonic();
  const MonotonicTime local = clock.FromMonotonic(truth);
  const SessionTime mapped = client.mapping().ToSession(local);
  return Duration(mapped.ns() - truth.ns());
}

TEST(ClockSyncLoopback, RecoversInjectedOffset) {
  server::ClockResponder responder(1, Key('k'), Ring('k'));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock({Milliseconds(-37), 0, MonotonicTime::Invalid()});
  clocksync::ClockSyncClient client(Options(responder.port()), &clock, 1, Key('k'), "n1", Ring('k'));
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(client.RunBurst()) << "burst " << i;
  const auto mapping = client.mapping();
  ASSERT_TRUE(mapping.valid());
  // session - local = +37 ms.
  // session - local = +37 ms. Accuracy goals (<= 100 us) are measured by bench_sync on an
  // idle machine; here the machine may be loaded, so the test holds the estimate to its own
  // stated uncertainty (which includes the rtt/2 bound) and to 1 ms.
  EXPECT_NEAR(ToMicroseconds(mapping.offset), 37000.0, 1000.0) << mapping.ToString();
  EXPECT_GT(mapping.uncertainty, Duration(0));
  const Duration error = MappingError(client, clock);
  EXPECT_LE(std::abs(error.count()), std::max(mapping.uncertainty, Microseconds(20)).count())
      << "error " << FormatDuration(error) << " " << mapping.ToString();
  const auto counters = client.counters();
  EXPECT_EQ(counters.replies_accepted + counters.timeouts + counters.replies_rejected, 48u);
  EXPECT_GE(counters.replies_accepted, 40u);
  EXPECT_EQ(client.Exchanges().size(), counters.replies_accepted);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // responder counts after sending
  EXPECT_GE(responder.counters().replies, counters.replies_accepted);
}

TEST(ClockSyncLoopback, RecoversInjectedDriftWithBackgroundThread) {
  server::ClockResponder responder(1, Key('k'), Ring('k'));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock({Milliseconds(250), 80.0, MonotonicTime::Invalid()});
  auto options = Options(responder.port());
  options.fast_bursts = 1000;
  options.fast_period = Milliseconds(40);
  clocksync::ClockSyncClient client(options, &clock, 1, Key('k'), "n1", Ring('k'));
  ASSERT_TRUE(client.Start().ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  client.Stop();
  const auto mapping = client.mapping();
  ASSERT_TRUE(mapping.valid());
  // local runs 80 ppm fast, so session - local shrinks: drift -80 ppm.
  EXPECT_NEAR(mapping.DriftPpm(), -80.0, 15.0) << mapping.ToString();
  EXPECT_LT(std::abs(MappingError(client, clock).count()), Milliseconds(1).count())
      << mapping.ToString();
}

// A node runs for days: the raw exchanges it keeps must not grow with its uptime (the soak
// saw ~3.4 MiB/h), while absolute indices let a take copy out every exchange of its own.
TEST(ClockSyncLoopback, RawExchangesAreARingWithAbsoluteIndices) {
  server::ClockResponder responder(1, Key('k'), Ring('k'));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock({Milliseconds(5), 0, MonotonicTime::Invalid()});
  auto options = Options(responder.port());
  options.burst_size = 8;
  options.keep_exchanges = 64;
  clocksync::ClockSyncClient client(options, &clock, 1, Key('k'), "n1", Ring('k'));
  std::vector<clocksync::RawExchange> copied;  // what a take copies out as it goes
  std::size_t next = 0;
  for (int i = 0; i < 30; ++i) {
    client.RunBurst();
    auto fresh = client.Exchanges(next, &next);
    copied.insert(copied.end(), fresh.begin(), fresh.end());
    ASSERT_LE(client.Exchanges().size(), 64u) << "burst " << i;
  }
  const auto counters = client.counters();
  ASSERT_GT(counters.replies_accepted, 64u) << "loopback answered too few to wrap the ring";
  EXPECT_EQ(client.exchange_count(), counters.replies_accepted);
  EXPECT_EQ(client.Exchanges().size(), 64u);
  EXPECT_EQ(client.first_kept_index(), client.exchange_count() - 64);
  // Nothing lost or repeated by the copy, in order.
  ASSERT_EQ(copied.size(), counters.replies_accepted);
  for (std::size_t i = 1; i < copied.size(); ++i) EXPECT_LT(copied[i - 1].sequence, copied[i].sequence) << i;
  // Indices older than the ring give what is kept; the newest index gives the last one only.
  EXPECT_EQ(client.Exchanges(0).front().sequence, client.Exchanges().front().sequence);
  const auto last = client.Exchanges(client.exchange_count() - 1);
  ASSERT_EQ(last.size(), 1u);
  EXPECT_EQ(last[0].sequence, copied.back().sequence);
  EXPECT_TRUE(client.Exchanges(client.exchange_count()).empty());
  EXPECT_TRUE(client.mapping().valid());
  options.keep_exchanges = 10;
  EXPECT_FALSE(options.Check().ok());
}

TEST(ClockSyncLoopback, WrongKeyGetsNoAnswerAndIsCounted) {
  server::ClockResponder responder(1, Key('k'), Ring('k'));
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock;
  auto options = Options(responder.port());
  options.burst_size = 3;
  options.reply_timeout = Milliseconds(30);
  clocksync::ClockSyncClient forger(options, &clock, 1, Key('x'), "evil", Ring('k'));
  EXPECT_FALSE(forger.RunBurst());
  EXPECT_FALSE(forger.mapping().valid());
  EXPECT_EQ(forger.counters().timeouts, 3u);
  // Give the responder thread a moment to count the last one.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(responder.counters().verifier.count(proto::DatagramRejection::kBadMac), 3u);
  EXPECT_EQ(responder.counters().replies, 0u);
}

TEST(ClockSamplesCsv, RoundTripAndErrors) {
  std::vector<clocksync::RawExchange> in = {
      {5, 1, {MonotonicTime::FromNs(100), SessionTime::FromNs(150), SessionTime::FromNs(160),
              MonotonicTime::FromNs(220)}, true},
      {6, 1, {MonotonicTime::FromNs(-300), SessionTime::FromNs(-150), SessionTime::FromNs(-140),
              MonotonicTime::FromNs(-10)}, false}};
  const std::string text = clocksync::FormatClockSamplesCsv(in);
  auto out = clocksync::ParseClockSamplesCsv(text, "clock_samples.csv");
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  ASSERT_EQ(out->size(), 2u);
  EXPECT_EQ((*out)[0].sample.t3.ns(), 160);
  EXPECT_EQ((*out)[1].sample.t1.ns(), -300);
  EXPECT_TRUE((*out)[0].burst_best);
  EXPECT_FALSE((*out)[1].burst_best);
  auto bad = clocksync::ParseClockSamplesCsv(text + "7,1,2,3\n", "f.csv");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("f.csv:4"), std::string::npos) << bad.error().message;
  EXPECT_FALSE(clocksync::ParseClockSamplesCsv("nope\n", "g.csv").ok());
  // A negative sequence would wrap to 2^64-1, which the writer prints and the reader then refuses.
  auto negative = clocksync::ParseClockSamplesCsv(text + "-1,1,2,3,4,5,6,7,0\n", "n.csv");
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(negative.error().message.find("n.csv:4: sequence -1 is negative"), std::string::npos)
      << negative.error().message;
}

TEST(LocalClock, InverseAndInjectedOffset) {
  const MonotonicTime ref = MonotonicTime::FromNs(1000000000000);
  clocksync::LocalClock clock({Milliseconds(12), -40.0, ref});
  const MonotonicTime t = ref + Seconds(100);
  EXPECT_EQ(clock.FromMonotonic(t).ns(), t.ns() + 12000000 - 4000000);
  EXPECT_NEAR(static_cast<double>(clock.ToMonotonic(clock.FromMonotonic(t)).ns() - t.ns()), 0.0, 2.0);
  EXPECT_EQ(clock.InjectedOffsetAt(ref), Milliseconds(12));
  EXPECT_FALSE((clocksync::LocalClockOptions{Duration(0), 5000, ref}).Check().ok());
  EXPECT_TRUE(clocksync::LocalClock().is_identity());
}

}  // namespace
}  // namespace swimcap

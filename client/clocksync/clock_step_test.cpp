// The clock-step test hook (LocalClock::Step) and the clock sync's step detection, over
// loopback UDP against the server's real responder: a node clock stepped by +-1 s while the
// client runs must be seen at the next burst (offset jump beyond the bound), the estimate
// refitted from there, and the step's doubt window must hold every local reading taken
// between the last agreeing exchange and the one that saw it.
#include <gtest/gtest.h>

#include <thread>

#include "client/clocksync/clock_sync_client.h"
#include "client/clocksync/local_clock.h"
#include "server/clock_responder.h"

namespace swimcap {
namespace {

std::vector<std::uint8_t> Key() { return std::vector<std::uint8_t>(32, 0x5a); }

proto::Keyring Ring() {
  proto::Keyring ring;
  EXPECT_TRUE(ring.Add(1, Key()).ok());
  return ring;
}

clocksync::ClockSyncOptions Options(std::uint16_t port) {
  clocksync::ClockSyncOptions o;
  o.server_host = "127.0.0.1";
  o.server_port = port;
  o.burst_size = 6;
  o.burst_spacing = Microseconds(500);
  o.reply_timeout = Milliseconds(200);
  return o;
}

/// |mapped - true| session time at the clock's current reading.
Duration MappingError(const clocksync::ClockSyncClient& client, const clocksync::LocalClock& clock) {
  const MonotonicTime truth = NowMonotonic();
  return Duration(client.mapping().ToSession(clock.FromMonotonic(truth)).ns() - truth.ns());
}

void RunBursts(clocksync::ClockSyncClient& client, int n) {
  for (int i = 0; i < n; ++i) {
    ASSERT_TRUE(client.RunBurst()) << "burst " << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

TEST(LocalClock, StepMovesEveryLaterReading) {
  clocksync::LocalClock clock({Milliseconds(12), -80.0, MonotonicTime::FromNs(1'000'000'000)});
  const MonotonicTime t = MonotonicTime::FromNs(5'000'000'000);
  const MonotonicTime before = clock.FromMonotonic(t);
  ASSERT_TRUE(clock.Step(Seconds(1)).ok());
  EXPECT_EQ(clock.FromMonotonic(t) - before, Seconds(1));
  EXPECT_EQ(clock.stepped(), Seconds(1));
  EXPECT_NEAR(static_cast<double>(clock.ToMonotonic(clock.FromMonotonic(t)).ns() - t.ns()), 0.0, 2.0);
  ASSERT_TRUE(clock.Step(-Seconds(3)).ok());
  EXPECT_EQ(clock.FromMonotonic(t) - before, -Seconds(2));
  EXPECT_NEAR(static_cast<double>(clock.ToMonotonic(clock.FromMonotonic(t)).ns() - t.ns()), 0.0, 2.0);
  // An identity clock stops being one once stepped (ObservedCamera maps frames through it).
  clocksync::LocalClock identity;
  EXPECT_TRUE(identity.is_identity());
  ASSERT_TRUE(identity.Step(Milliseconds(1)).ok());
  EXPECT_FALSE(identity.is_identity());
  // More than a day in all is refused and leaves the clock as it was.
  EXPECT_FALSE(identity.Step(Seconds(86400)).ok());
  EXPECT_EQ(identity.stepped(), Milliseconds(1));
}

TEST(ClockStep, DetectedAtTheNextBurstBothWaysAndRefitted) {
  server::ClockResponder responder(1, Key(), Ring());
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock({Milliseconds(-37), 65.0, MonotonicTime::Invalid()});
  clocksync::ClockSyncClient client(Options(responder.port()), &clock, 1, Key(), "n2", Ring());
  RunBursts(client, 6);
  ASSERT_TRUE(client.mapping().valid());
  EXPECT_EQ(client.counters().clock_steps, 0u) << "no step without one";

  for (const Duration step : {Seconds(1), -Seconds(1)}) {
    SCOPED_TRACE(FormatDuration(step));
    const std::uint64_t steps_before = client.counters().clock_steps;
    const Duration offset_before = client.mapping().offset;
    const MonotonicTime read_before = clock.Now();
    ASSERT_TRUE(clock.Step(step).ok());
    const MonotonicTime read_after = clock.Now();
    ASSERT_TRUE(client.RunBurst());
    ASSERT_EQ(client.counters().clock_steps, steps_before + 1);
    const clocksync::ClockStep seen = client.steps().back();
    // offset = session - local: a local clock stepped by +1 s moves it by -1 s.
    EXPECT_NEAR(ToMilliseconds(seen.jump), -ToMilliseconds(step), 20.0);
    EXPECT_GT(seen.jump < Duration(0) ? -seen.jump : seen.jump, seen.bound);
    // Readings taken around the step, on either side, are inside the doubt window.
    EXPECT_LE(seen.doubt_from, read_before);
    EXPECT_GE(seen.doubt_to, read_before);
    EXPECT_LE(seen.doubt_from, read_after);
    EXPECT_GE(seen.doubt_to, read_after);
    // Refitted from the burst that saw it: already right, and it stays so without new steps.
    EXPECT_NEAR(ToMilliseconds(client.mapping().offset - offset_before), -ToMilliseconds(step), 20.0);
    EXPECT_LE(std::abs(MappingError(client, clock).count()),
              std::max(client.mapping().uncertainty, Milliseconds(2)).count())
        << client.mapping().ToString();
    RunBursts(client, 4);
    EXPECT_EQ(client.counters().clock_steps, steps_before + 1) << "one step, reported once";
    EXPECT_LE(std::abs(MappingError(client, clock).count()),
              std::max(client.mapping().uncertainty, Milliseconds(2)).count())
        << client.mapping().ToString();
  }
  EXPECT_EQ(client.steps().size(), 2u);
}

TEST(ClockStep, SmallStepsBelowTheBoundAreNotSteps) {
  server::ClockResponder responder(1, Key(), Ring());
  ASSERT_TRUE(responder.Start("127.0.0.1", 0).ok());
  clocksync::LocalClock clock({Milliseconds(250), -200.0, MonotonicTime::Invalid()});
  clocksync::ClockSyncClient client(Options(responder.port()), &clock, 1, Key(), "n3", Ring());
  RunBursts(client, 5);
  // 2 ms is below the 20 ms threshold: followed by the fit, never reported as a step.
  ASSERT_TRUE(clock.Step(Milliseconds(2)).ok());
  RunBursts(client, 5);
  EXPECT_EQ(client.counters().clock_steps, 0u);
  EXPECT_TRUE(client.steps().empty());
}

TEST(ClockStep, OptionsAreChecked) {
  clocksync::ClockSyncOptions o = Options(7701);
  EXPECT_TRUE(o.Check().ok());
  o.step_threshold = Duration(0);
  EXPECT_FALSE(o.Check().ok());
  o = Options(7701);
  o.step_factor = 0.5;
  EXPECT_FALSE(o.Check().ok());
}

}  // namespace
}  // namespace swimcap

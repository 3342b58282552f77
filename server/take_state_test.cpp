#include "server/take_state.h"

#include <gtest/gtest.h>

namespace swimcap::server {
namespace {

SessionTime T(std::int64_t ms) { return SessionTime::FromNs(ms * 1000000); }

TEST(TakeStateMachine, FullCycleAssignsNumbersAndFolders) {
  TakeStateMachine takes("pool-2026-12-14");
  EXPECT_EQ(takes.state(), TakeState::kIdle);
  auto armed = takes.Arm("crawl_fast");
  ASSERT_TRUE(armed.ok()) << armed.error().ToString();
  EXPECT_EQ(armed->id, "001");
  EXPECT_EQ(armed->output_dir, "pool-2026-12-14/001_crawl_fast");
  EXPECT_EQ(takes.state(), TakeState::kArmed);
  ASSERT_TRUE(takes.Start(T(1000), false).ok());
  EXPECT_EQ(takes.state(), TakeState::kRecording);
  ASSERT_TRUE(takes.Stop(T(5000)).ok());
  EXPECT_EQ(takes.state(), TakeState::kStopping);
  auto done = takes.Finish();
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->outcome, TakeOutcome::kStopped);
  EXPECT_EQ(done->t0, T(1000));
  EXPECT_EQ(done->t1, T(5000));
  EXPECT_EQ(takes.state(), TakeState::kIdle);
  EXPECT_FALSE(takes.current().has_value());

  auto second = takes.Arm("gait");
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(second->id, "002");
  ASSERT_EQ(takes.finished().size(), 1u);
}

TEST(TakeStateMachine, EveryCommandIsCheckedAgainstTheState) {
  TakeStateMachine takes("s");
  auto start = takes.Start(T(1), false);
  ASSERT_FALSE(start.ok());
  EXPECT_EQ(start.error().code, ErrorCode::kState);
  EXPECT_NE(start.error().message.find("state idle"), std::string::npos) << start.error().message;
  EXPECT_EQ(takes.Stop(T(2)).error().code, ErrorCode::kState);
  EXPECT_EQ(takes.Finish().error().code, ErrorCode::kState);
  EXPECT_EQ(takes.Abort().error().code, ErrorCode::kState);

  ASSERT_TRUE(takes.Arm("a").ok());
  auto arm_again = takes.Arm("b");
  ASSERT_FALSE(arm_again.ok());
  EXPECT_EQ(arm_again.error().code, ErrorCode::kState);
  EXPECT_NE(arm_again.error().message.find("001"), std::string::npos);
  EXPECT_EQ(takes.Stop(T(2)).error().code, ErrorCode::kState);
  EXPECT_EQ(takes.Finish().error().code, ErrorCode::kState);

  ASSERT_TRUE(takes.Start(T(10), true).ok());
  EXPECT_EQ(takes.Start(T(11), false).error().code, ErrorCode::kState);
  EXPECT_EQ(takes.Arm("c").error().code, ErrorCode::kState);
  EXPECT_EQ(takes.Finish().error().code, ErrorCode::kState);
  // T1 must come after T0.
  EXPECT_EQ(takes.Stop(T(10)).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(takes.state(), TakeState::kRecording);
  ASSERT_TRUE(takes.Stop(T(20)).ok());
  EXPECT_EQ(takes.Stop(T(30)).error().code, ErrorCode::kState);
  EXPECT_TRUE(takes.current()->immediate);
}

TEST(TakeStateMachine, AbortFromEveryActiveState) {
  TakeStateMachine takes("s");
  ASSERT_TRUE(takes.Arm("a").ok());
  auto a = takes.Abort();
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->outcome, TakeOutcome::kAborted);
  ASSERT_TRUE(takes.Arm("b").ok());
  ASSERT_TRUE(takes.Start(T(1), false).ok());
  ASSERT_TRUE(takes.Abort().ok());
  ASSERT_TRUE(takes.Arm("c").ok());
  ASSERT_TRUE(takes.Start(T(1), false).ok());
  ASSERT_TRUE(takes.Stop(T(2)).ok());
  ASSERT_TRUE(takes.Abort().ok());
  EXPECT_EQ(takes.finished().size(), 3u);
  // An aborted take still used its number: names never collide on disk.
  EXPECT_EQ(takes.Arm("d")->id, "004");
}

TEST(TakeStateMachine, RejectsBadNamesAndContinuesNumbering) {
  TakeStateMachine takes("s", 41);
  for (const char* bad : {"", "..", "a/b", "with space", "ü"}) {
    auto r = takes.Arm(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(takes.state(), TakeState::kIdle);
  }
  EXPECT_FALSE(takes.Arm(std::string(65, 'x')).ok());
  EXPECT_EQ(takes.Arm("ok.name-1")->id, "041");
  EXPECT_NE(ValidateTakeName("a/b").error().message.find("'/'"), std::string::npos);
}

TEST(TakeStateMachine, StartNeedsValidTime) {
  TakeStateMachine takes("s");
  ASSERT_TRUE(takes.Arm("a").ok());
  EXPECT_EQ(takes.Start(SessionTime::Invalid(), false).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(takes.state(), TakeState::kArmed);
}

TEST(TakeStateMachine, FramesWrittenPerNodeOnTheCurrentAndFinishedTakes) {
  TakeStateMachine takes("s");
  EXPECT_EQ(takes.NoteFramesWritten("001", "n1", 5).error().code, ErrorCode::kNotFound);
  ASSERT_TRUE(takes.Arm("a").ok());
  ASSERT_TRUE(takes.Start(T(1000), false).ok());
  ASSERT_TRUE(takes.Stop(T(2000)).ok());
  ASSERT_TRUE(takes.NoteFramesWritten("001", "n1", 50).ok());
  auto done = takes.Finish();
  ASSERT_TRUE(done.ok());
  EXPECT_EQ(done->frames_written.at("n1"), 50u);
  // A node whose STOP ack came after the take was finished (stop-ack timeout).
  ASSERT_TRUE(takes.NoteFramesWritten("001", "n2", 48).ok());
  ASSERT_EQ(takes.finished().size(), 1u);
  EXPECT_EQ(takes.finished()[0].frames_written.size(), 2u);
  EXPECT_EQ(takes.finished()[0].frames_written.at("n2"), 48u);
  EXPECT_FALSE(takes.NoteFramesWritten("002", "n1", 1).ok());
}

TEST(TakeStateMachine, RestoreContinuesATakeAndTheNumbering) {
  TakeStateMachine first("pool");
  ASSERT_TRUE(first.Arm("a").ok());
  ASSERT_TRUE(first.Start(T(1000), false).ok());
  const TakeInfo recording = *first.current();

  TakeStateMachine restarted("pool");
  ASSERT_TRUE(restarted.Restore(2, recording, TakeState::kRecording).ok());
  EXPECT_EQ(restarted.state(), TakeState::kRecording);
  EXPECT_EQ(restarted.current()->id, "001");
  ASSERT_TRUE(restarted.Stop(T(3000)).ok());
  ASSERT_TRUE(restarted.Finish().ok());
  auto next = restarted.Arm("b");
  ASSERT_TRUE(next.ok());
  EXPECT_EQ(next->id, "002") << "numbering continues after the restored take";

  TakeStateMachine idle("pool", 3);
  ASSERT_TRUE(idle.Restore(7, std::nullopt, TakeState::kIdle).ok());
  EXPECT_EQ(idle.next_number(), 7u);
  ASSERT_TRUE(idle.Restore(2, std::nullopt, TakeState::kIdle).ok());
  EXPECT_EQ(idle.next_number(), 7u) << "never goes back";

  TakeStateMachine bad("pool");
  EXPECT_EQ(bad.Restore(2, recording, TakeState::kArmed).error().code, ErrorCode::kInvalidArgument)
      << "an armed take has no T0";
  EXPECT_EQ(bad.Restore(2, std::nullopt, TakeState::kRecording).error().code, ErrorCode::kInvalidArgument);
  TakeInfo other = recording;
  other.output_dir = "elsewhere/001_a";
  EXPECT_EQ(bad.Restore(2, other, TakeState::kRecording).error().code, ErrorCode::kInvalidArgument);
  ASSERT_TRUE(bad.Restore(1, recording, TakeState::kRecording).ok());
  EXPECT_EQ(bad.Restore(1, recording, TakeState::kRecording).error().code, ErrorCode::kState);
}

}  // namespace
}  // namespace swimcap::server

// FramesCsvTail: counts exactly the whole committed lines of a growing frames.csv.
#include "client/session/take_stats.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "capture/recording/sidecar/frames_csv.h"

namespace swimcap::session {
namespace {

using capture::recording::FormatFrameRecord;
using capture::recording::FrameRecord;
using capture::recording::FrameStatus;

std::string Line(std::int64_t index, FrameStatus status, std::uint32_t count = 1) {
  FrameRecord r;
  r.index = index;
  r.status = status;
  r.count = count;
  r.sequence = static_cast<std::uint64_t>(index);
  r.host_ns = 1000 + index;
  r.session_ns = 2000 + index;
  return FormatFrameRecord(r);
}

class FramesCsvTailTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("swimcap-tail-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "cam0.frames.csv").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  void Append(const std::string& text) {
    std::ofstream out(path_, std::ios::app);
    out << text;
  }
  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(FramesCsvTailTest, CountsCommittedLinesByStatusAcrossPolls) {
  FramesCsvTail tail(path_);
  ASSERT_TRUE(tail.Poll().ok()) << "a file that does not exist yet counts nothing";
  EXPECT_EQ(tail.counts().lines, 0u);
  Append(std::string(capture::recording::FramesCsvHeader()) + "\n");
  Append(Line(0, FrameStatus::kWritten) + Line(1, FrameStatus::kWritten));
  ASSERT_TRUE(tail.Poll().ok());
  EXPECT_EQ(tail.counts().written, 2u);
  // A line the writer is still appending is not counted until it is whole.
  const std::string damaged = Line(2, FrameStatus::kDamaged);
  Append(damaged.substr(0, 5));
  ASSERT_TRUE(tail.Poll().ok());
  EXPECT_EQ(tail.counts().written, 2u);
  Append(damaged.substr(5) + Line(-1, FrameStatus::kDroppedDevice, 3) + Line(-1, FrameStatus::kDroppedQueueFull));
  ASSERT_TRUE(tail.Poll().ok());
  const CommittedCounts& c = tail.counts();
  EXPECT_EQ(c.written, 3u);
  EXPECT_EQ(c.damaged, 1u);
  EXPECT_EQ(c.device_gap, 3u);
  EXPECT_EQ(c.queue_full, 1u);
  EXPECT_EQ(c.lines, 5u);
  EXPECT_EQ(c.received(), 4u);
  ASSERT_TRUE(tail.Poll().ok());
  EXPECT_EQ(tail.counts().lines, 5u) << "nothing new: nothing counted twice";
}

TEST_F(FramesCsvTailTest, ABadLineIsAnErrorNamingFileAndLine) {
  Append(std::string(capture::recording::FramesCsvHeader()) + "\n" + Line(0, FrameStatus::kWritten) +
         "1,exploded,1,0,1,,,,,0\n");
  FramesCsvTail tail(path_);
  const Status st = tail.Poll();
  ASSERT_FALSE(st.ok());
  EXPECT_THAT(st.error().message, ::testing::HasSubstr(path_ + ":3"));
  EXPECT_THAT(st.error().message, ::testing::HasSubstr("exploded"));
  Append("");
  FramesCsvTail bad_count((dir_ / "other.csv").string());
  std::ofstream((dir_ / "other.csv").string()) << "h\n0,written,x,0\n";
  EXPECT_THAT(bad_count.Poll().error().message, ::testing::HasSubstr("other.csv:2: count 'x'"));
}

}  // namespace
}  // namespace swimcap::session

#include "processing/io/progress.h"

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

namespace swimcap::processing {
namespace {

std::string Contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string out;
  char buf[256];
  while (std::fgets(buf, sizeof buf, f) != nullptr) out += buf;
  return out;
}

// Not a terminal (a log file, a batch job): one plain line per quarter, the last at 100 %.
TEST(ProgressBar, PlainLinesAtEachQuarterWhenNotATerminal) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressBar bar("carving", 8, f);
    for (int i = 0; i < 8; ++i) bar.Advance();
    EXPECT_EQ(bar.done(), 8);
  }
  EXPECT_EQ(Contents(f), "carving: 2/8\ncarving: 4/8\ncarving: 6/8\ncarving: 8/8\n");
  std::fclose(f);
}

TEST(ProgressBar, UnfinishedWorkReportsWhereItStoppedAndNeverOvershoots) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressBar bar("frames", 10, f);
    bar.Advance(3);
    bar.Advance(1);
  }
  // 3/10 crosses 25 %; the destructor's line says where the work stopped.
  EXPECT_EQ(Contents(f), "frames: 3/10\nframes: 4/10\n");
  std::rewind(f);
  {
    ProgressBar bar("x", 2, f);
    bar.Advance(5);
    EXPECT_EQ(bar.done(), 2);
  }
  std::fclose(f);
  ProgressBar silent("silent", 3, nullptr);
  silent.Advance();
  EXPECT_EQ(silent.done(), 1);
}

}  // namespace
}  // namespace swimcap::processing

#include "common/log.h"

#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/ostream_sink.h>

namespace swimcap::log {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// Captures formatted messages.
class CaptureSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<std::string> lines() {
    std::lock_guard lock(mutex_);
    return lines_;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t buffer;
    formatter_->format(msg, buffer);
    lines_.push_back(fmt::to_string(buffer));
  }
  void flush_() override {}

 private:
  std::vector<std::string> lines_;
};

class ThrowingSink : public spdlog::sinks::base_sink<std::mutex> {
 protected:
  void sink_it_(const spdlog::details::log_msg&) override { throw std::runtime_error("disk on fire"); }
  void flush_() override { throw std::runtime_error("flush on fire"); }
};

// Each test installs its own capture sink and restores default levels afterwards.
class LogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    sink_ = std::make_shared<CaptureSink>();
    AddSink(sink_);
    ASSERT_TRUE(SetLevels("off").ok());  // keep stderr quiet; each test sets what it needs
  }
  void TearDown() override {
    RemoveSink(sink_);
    ASSERT_TRUE(SetLevels("").ok());
  }
  std::shared_ptr<CaptureSink> sink_;
};

TEST(LevelSpec, Parses) {
  auto spec = ParseLevelSpec("info,capture=debug, server = warn ,capture.aravis=trace,processing=off");
  ASSERT_TRUE(spec.ok()) << spec.error().ToString();
  EXPECT_EQ(spec->default_level, spdlog::level::info);
  EXPECT_EQ(spec->categories.at("capture"), spdlog::level::debug);
  EXPECT_EQ(spec->categories.at("server"), spdlog::level::warn);
  EXPECT_EQ(spec->categories.at("capture.aravis"), spdlog::level::trace);
  EXPECT_EQ(spec->categories.at("processing"), spdlog::level::off);

  auto only_category = ParseLevelSpec("sim=error");
  ASSERT_TRUE(only_category.ok());
  EXPECT_FALSE(only_category->default_level.has_value());

  auto later_wins = ParseLevelSpec("capture=debug,capture=warning,error");
  ASSERT_TRUE(later_wins.ok());
  EXPECT_EQ(later_wins->categories.at("capture"), spdlog::level::warn);
  EXPECT_EQ(later_wins->default_level, spdlog::level::err);

  auto empty = ParseLevelSpec("");
  ASSERT_TRUE(empty.ok());
  EXPECT_FALSE(empty->default_level.has_value());
  EXPECT_TRUE(empty->categories.empty());
}

TEST(LevelSpec, RejectsBadSpecsNamingTheEntry) {
  const std::pair<const char*, const char*> cases[] = {
      {"verbose", "log level spec 'verbose': unknown level 'verbose'"},
      {"info,captur=debug", "unknown category 'captur' (did you mean 'capture'?)"},
      {"network=debug", "unknown category 'network' (known: common, proto"},
      {"capture=", "unknown level ''"},
      {"=debug", "entry '=debug' has no category"},
      {"info,,debug", "empty entry"},
      {"capture.=debug", "malformed category 'capture.'"},
      {"capture=loud", "unknown level 'loud'"},
  };
  for (const auto& [spec, message] : cases) {
    auto parsed = ParseLevelSpec(spec);
    ASSERT_FALSE(parsed.ok()) << spec;
    EXPECT_EQ(parsed.error().code, ErrorCode::kInvalidArgument);
    EXPECT_THAT(parsed.error().message, HasSubstr(message)) << spec;
  }
  // A bad spec changes nothing.
  ASSERT_TRUE(SetLevels("warn").ok());
  EXPECT_FALSE(SetLevels("debug,nonsense=1").ok());
  EXPECT_EQ(LevelOf("capture"), spdlog::level::warn);
  ASSERT_TRUE(SetLevels("").ok());
  EXPECT_EQ(LevelOf("capture"), spdlog::level::info);
}

TEST_F(LogTest, MessagesReachTheSinkWithCategoryAndLevel) {
  ASSERT_TRUE(SetLevels("warn,capture=debug").ok());
  Get("capture")->debug("camera {} opened", "Fake_1");
  Get("server")->info("not shown");
  Get("server")->warn("node {} lost", 3);
  Get("capture.aravis")->debug("sub-category inherits debug");
  Get("capture")->trace("below debug");
  const auto lines = sink_->lines();
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_THAT(lines[0], HasSubstr(" capture debug: camera Fake_1 opened"));
  EXPECT_THAT(lines[1], HasSubstr(" server warning: node 3 lost"));
  EXPECT_THAT(lines[2], HasSubstr(" capture.aravis debug: sub-category inherits debug"));
  // UTC timestamp in front: "2026-12-14 20:27:37.123 ".
  EXPECT_EQ(lines[0][4], '-');
  EXPECT_EQ(lines[0][10], ' ');
  EXPECT_EQ(lines[0][19], '.');
}

TEST_F(LogTest, LevelsApplyToExistingAndLaterLoggers) {
  auto proto = Get("proto");
  ASSERT_TRUE(SetLevels("error,proto=info,capture.v4l2=debug").ok());
  EXPECT_EQ(proto->level(), spdlog::level::info);
  EXPECT_EQ(Get("client")->level(), spdlog::level::err);
  EXPECT_EQ(Get("capture.v4l2")->level(), spdlog::level::debug);
  EXPECT_EQ(Get("capture.v4l2.sub")->level(), spdlog::level::debug);  // most specific prefix
  EXPECT_EQ(Get("capture")->level(), spdlog::level::err);
  EXPECT_EQ(Get("proto"), proto);  // one logger per category
  ASSERT_TRUE(SetLevels("").ok());
  EXPECT_EQ(proto->level(), spdlog::level::info);  // default level
  EXPECT_EQ(Get("capture.v4l2")->level(), spdlog::level::info);
}

TEST_F(LogTest, ALogCallNeverThrows) {
  ASSERT_TRUE(SetLevels("info").ok());
  auto throwing = std::make_shared<ThrowingSink>();
  AddSink(throwing);
  EXPECT_NO_THROW(Get("sim")->error("the sink throws"));
  EXPECT_NO_THROW(Get("sim")->info(fmt::runtime("{} {} needs two arguments"), 1));
  EXPECT_NO_THROW(Flush());
  RemoveSink(throwing);
  // The capture sink still got the first message.
  const auto lines = sink_->lines();
  ASSERT_FALSE(lines.empty());
  EXPECT_THAT(lines[0], HasSubstr("sim error: the sink throws"));
}

TEST_F(LogTest, FileSink) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("swimcap-log-test-" + std::to_string(::getpid()) + ".log")).string();
  ASSERT_TRUE(AddFileSink(path).ok());
  ASSERT_TRUE(SetLevels("info").ok());
  Get("processing")->info("carved {} voxels", 12345);
  Flush();
  std::ifstream in(path);
  std::stringstream contents;
  contents << in.rdbuf();
  EXPECT_THAT(contents.str(), HasSubstr("processing info: carved 12345 voxels"));
  // spdlog creates missing parent directories; a parent that is a regular file fails.
  const std::string under_a_file = path + "/swimcap.log";
  const Status bad = AddFileSink(under_a_file);
  std::filesystem::remove(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.error().message, HasSubstr(under_a_file + ": cannot open log file"));
}

TEST_F(LogTest, ConcurrentLoggingFromManyThreads) {
  ASSERT_TRUE(SetLevels("info").ok());
  constexpr int kThreads = 4, kMessages = 500;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([t] {
      const std::string category = Categories()[static_cast<std::size_t>(t) % Categories().size()];
      for (int i = 0; i < kMessages; ++i) Get(category)->info("thread {} message {}", t, i);
    });
  }
  threads.emplace_back([] {
    for (int i = 0; i < 50; ++i) (void)SetLevels(i % 2 ? "info" : "info,capture=debug");
  });
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(sink_->lines().size(), static_cast<std::size_t>(kThreads * kMessages));
}

}  // namespace
}  // namespace swimcap::log

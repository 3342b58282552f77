#include "common/json_file.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/atomic_file.h"

namespace swimcap {
namespace {

using ::testing::HasSubstr;

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("swimcap-json-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }
  std::size_t EntryCount() const {
    return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(path_),
                                                  std::filesystem::directory_iterator()));
  }

 private:
  static inline int counter_ = 0;
  std::filesystem::path path_;
};

TEST(JsonFile, WriteThenReadRoundTrip) {
  TempDir dir;
  const std::string path = dir.File("manifest.json");
  nlohmann::json manifest = {
      {"take", "take-007"},
      {"t0_session_ns", 1234567890123456789LL},
      {"devices", {{{"id", "Fake_1"}, {"drops", 0}}, {{"id", "dv0"}, {"drops", 3}}}},
      {"name", "caf\xC3\xA9"},
  };
  ASSERT_TRUE(WriteJsonFileAtomically(manifest, path).ok());
  auto back = ReadJsonFile(path);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(*back, manifest);
  EXPECT_EQ((*back)["t0_session_ns"].get<std::int64_t>(), 1234567890123456789LL);  // int64 exact
  auto text = ReadFileToString(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->back(), '\n');
  EXPECT_THAT(*text, HasSubstr("\n  \"take\": \"take-007\""));  // pretty, indent 2

  // Replacing keeps exactly one file in the directory (no temporaries left).
  manifest["take"] = "take-008";
  ASSERT_TRUE(WriteJsonFileAtomically(manifest, path, -1).ok());
  EXPECT_EQ(dir.EntryCount(), 1u);
  EXPECT_EQ(ReadJsonFile(path).value()["take"], "take-008");
  EXPECT_EQ(ReadFileToString(path).value().find('\n'), std::string::npos);  // compact
}

TEST(JsonFile, SyntaxErrorsNameFileAndByteOffset) {
  const std::string text = "{\n  \"take\": \"t1\",\n  \"drops\": tru\n}\n";
  auto parsed = ParseJson(text, "take-1/node-a/manifest.json");
  ASSERT_FALSE(parsed.ok());
  EXPECT_EQ(parsed.error().code, ErrorCode::kInvalidArgument);
  const std::string& m = parsed.error().message;
  EXPECT_THAT(m, HasSubstr("take-1/node-a/manifest.json: JSON syntax error at byte "));
  EXPECT_THAT(m, HasSubstr("(line 3, column "));
  EXPECT_THAT(m, HasSubstr("invalid literal"));
  // The reported byte really is where the bad literal is.
  const std::size_t at = m.find("at byte ") + 8;
  const std::size_t byte = std::stoul(m.substr(at));
  EXPECT_GE(byte, text.find("tru"));
  EXPECT_LE(byte, text.find("tru") + 4);

  auto truncated = ParseJson("{\"a\": [1, 2", "m.json");
  ASSERT_FALSE(truncated.ok());
  EXPECT_THAT(truncated.error().message, HasSubstr("m.json: JSON syntax error at byte 11 (line 1, column 12)"));
  auto empty = ParseJson("", "m.json");
  ASSERT_FALSE(empty.ok());
  EXPECT_THAT(empty.error().message, HasSubstr("m.json: JSON syntax error at byte 0 (line 1, column 1)"));
  auto trailing = ParseJson("{} x", "m.json");
  ASSERT_FALSE(trailing.ok());
  EXPECT_THAT(trailing.error().message, HasSubstr("at byte 3"));
}

TEST(JsonFile, ReadErrorsNameTheFile) {
  auto missing = ReadJsonFile("/nonexistent/manifest.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(missing.error().message, HasSubstr("/nonexistent/manifest.json: cannot open"));
  TempDir dir;
  auto directory = ReadFileToString(dir.File(""));
  ASSERT_FALSE(directory.ok());
  EXPECT_THAT(directory.error().message, HasSubstr("is a directory"));
}

TEST(JsonFile, InvalidUtf8IsRefusedAndNothingIsWritten) {
  TempDir dir;
  const std::string path = dir.File("manifest.json");
  const Status status = WriteJsonFileAtomically({{"name", "bad \xC1 byte"}}, path);
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, HasSubstr(path + ": cannot serialize JSON"));
  EXPECT_EQ(dir.EntryCount(), 0u);
}

TEST(AtomicFile, FailedWriteLeavesNoTemporaryAndKeepsTheTarget) {
  TempDir dir;
  // The target is a directory: rename fails after the temporary was written.
  std::filesystem::create_directory(dir.File("target"));
  const Status status = WriteFileAtomically(dir.File("target"), "data");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().code, ErrorCode::kIo);
  EXPECT_THAT(status.error().message, HasSubstr(dir.File("target") + ": rename failed"));
  EXPECT_EQ(dir.EntryCount(), 1u);  // only the directory itself
  EXPECT_TRUE(std::filesystem::is_directory(dir.File("target")));

  const Status no_dir = WriteFileAtomically(dir.File("missing/x.json"), "data");
  ASSERT_FALSE(no_dir.ok());
  EXPECT_THAT(no_dir.error().message, HasSubstr("missing/x.json: cannot create temporary file"));
}

TEST(AtomicFile, RelativePathInCurrentDirectory) {
  TempDir dir;
  const auto previous = std::filesystem::current_path();
  std::filesystem::current_path(dir.File(""));
  const Status status = WriteFileAtomically("plain.txt", "hello");
  std::filesystem::current_path(previous);
  ASSERT_TRUE(status.ok()) << status.error().ToString();
  EXPECT_EQ(ReadFileToString(dir.File("plain.txt")).value(), "hello");
}

TEST(AtomicFile, KillDuringRewritesNeverLeavesAHalfFile) {
  // A child rewrites a 1 MB manifest as fast as it can; the parent SIGKILLs it at varied
  // moments. Each time, the file must parse and be one complete version.
  TempDir dir;
  const std::string path = dir.File("manifest.json");
  const std::string payload(1 << 20, 'x');
  ASSERT_TRUE(WriteJsonFileAtomically({{"version", -1}, {"payload", payload}}, path).ok());
  for (int round = 0; round < 6; ++round) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int version = 0;; ++version) {
        if (!WriteJsonFileAtomically({{"version", version}, {"payload", payload}}, path).ok()) ::_exit(2);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20 + 15 * round));
    ASSERT_EQ(::kill(child, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exited by itself: write failed";
    auto back = ReadJsonFile(path);
    ASSERT_TRUE(back.ok()) << "round " << round << ": " << back.error().ToString();
    EXPECT_EQ((*back)["payload"].get<std::string>().size(), payload.size());
    EXPECT_TRUE((*back)["version"].is_number_integer());
  }
}

}  // namespace
}  // namespace swimcap

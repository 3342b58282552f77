#include "common/preflight/preflight.h"

#include <netinet/in.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace swimcap::preflight {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const char* tag) {
  std::string templ = (fs::temp_directory_path() / (std::string("swimcap-preflight-") + tag + "-XXXXXX")).string();
  const char* made = ::mkdtemp(templ.data());
  EXPECT_NE(made, nullptr);
  return templ;
}

constexpr std::int64_t kMiB = 1 << 20;
constexpr std::int64_t kDvPal = 144000 * 25;  // bytes/s of one PAL DV camera

TEST(Preflight, SocketBufferTooSmallIsAFailureWithTheSysctlFix) {
  // The Debian default; a GigE stream asks for 4 MiB.
  const Finding f = CheckSocketBuffer(212992, 4 * kMiB, 2);
  EXPECT_EQ(f.severity, Severity::kError);
  EXPECT_NE(f.message.find("212992"), std::string::npos) << f.message;
  EXPECT_NE(f.fix.find("sysctl -w net.core.rmem_max="), std::string::npos) << f.fix;
  EXPECT_NE(f.fix.find("60-swimcap.conf"), std::string::npos) << f.fix;
  EXPECT_EQ(CheckSocketBuffer(4 * kMiB, 4 * kMiB, 2).severity, Severity::kOk);
  EXPECT_EQ(CheckSocketBuffer(4 * kMiB - 1, 4 * kMiB, 1).severity, Severity::kError);
  // No GigE cameras: a small buffer does not matter.
  EXPECT_EQ(CheckSocketBuffer(212992, 4 * kMiB, 0).severity, Severity::kOk);
}

TEST(Preflight, ReadRmemMaxParsesProcFilesAndNamesBadOnes) {
  const fs::path dir = TempDir("rmem");
  std::ofstream(dir / "good") << "212992\n";
  std::ofstream(dir / "bad") << "lots\n";
  auto good = ReadRmemMax((dir / "good").string());
  ASSERT_TRUE(good) << good.error().ToString();
  EXPECT_EQ(*good, 212992);
  auto bad = ReadRmemMax((dir / "bad").string());
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find((dir / "bad").string()), std::string::npos);
  auto missing = ReadRmemMax((dir / "missing").string());
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  // The real machine has the file and a positive value.
  auto real = ReadRmemMax();
  ASSERT_TRUE(real) << real.error().ToString();
  EXPECT_GT(*real, 0);
  fs::remove_all(dir);
}

TEST(Preflight, DiskSpaceForNCamerasAndATakeLength) {
  // 6 DV cameras for 30 minutes = 6 * 3.6 MB/s * 1800 s = 38.9 GB, plus 512 MiB reserve.
  const std::int64_t rate = 6 * kDvPal;
  const std::int64_t needed = rate * 1800 + 512 * kMiB;
  EXPECT_EQ(CheckDiskSpace("/data", needed, rate, Seconds(1800), 512 * kMiB).severity, Severity::kOk);
  const Finding f = CheckDiskSpace("/data", needed - 1, rate, Seconds(1800), 512 * kMiB);
  EXPECT_EQ(f.severity, Severity::kError);
  EXPECT_NE(f.message.find("/data"), std::string::npos) << f.message;
  EXPECT_NE(f.fix.find("rsync"), std::string::npos) << f.fix;
  // Room left is reported in minutes: (needed - reserve) / rate = 30 min.
  EXPECT_NE(CheckDiskSpace("/data", needed, rate, Seconds(1800), 512 * kMiB).message.find("30.0 min"),
            std::string::npos);
}

TEST(Preflight, DiskSpeedNeedsAMargin) {
  EXPECT_EQ(CheckDiskSpeed("/d", 15 * kMiB, 10 * kMiB).severity, Severity::kOk);
  const Finding f = CheckDiskSpeed("/d", 14 * kMiB, 10 * kMiB);
  EXPECT_EQ(f.severity, Severity::kError);
  EXPECT_NE(f.message.find("14.0 MiB/s"), std::string::npos) << f.message;
}

TEST(Preflight, StreamRates) {
  EXPECT_EQ(StreamBytesPerSecond(0, 720, 576, 25, 1, /*dv=*/true), kDvPal);
  EXPECT_EQ(StreamBytesPerSecond(0, 720, 480, 30000, 1001, /*dv=*/true), 120000LL * 30000 / 1001);
  EXPECT_EQ(StreamBytesPerSecond(720 * 576 * 3 / 2, 720, 576, 25, 1, false), 720 * 576 * 3 / 2 * 25);
  EXPECT_EQ(StreamBytesPerSecond(0, 640, 480, 30, 1, false), 640 * 480 / 2 * 30);  // MJPEG estimate
  EXPECT_EQ(StreamBytesPerSecond(1000, 640, 480, 0, 1, false), 0);
}

TEST(Preflight, CamerasFoundOrMissingByName) {
  EXPECT_EQ(CheckCameras(2, 2, {}).severity, Severity::kOk);
  EXPECT_EQ(CheckCameras(0, 0, {}).severity, Severity::kError);
  const Finding none = CheckCameras(2, 0, {"cam0", "cam1"});
  EXPECT_EQ(none.severity, Severity::kError);
  EXPECT_NE(none.fix.find("--list"), std::string::npos);
  const Finding one = CheckCameras(2, 1, {"cam1"});
  EXPECT_EQ(one.severity, Severity::kError);
  EXPECT_NE(one.message.find("missing: cam1"), std::string::npos) << one.message;
}

TEST(Preflight, ClockUndisciplinedWarnsOnNodesFailsWhenRequired) {
  ClockState unsync;
  unsync.unsynchronized = true;
  unsync.max_error_us = 16000000;
  EXPECT_EQ(CheckClock(unsync, false).severity, Severity::kWarning);
  const Finding f = CheckClock(unsync, true);
  EXPECT_EQ(f.severity, Severity::kError);
  EXPECT_NE(f.fix.find("chrony"), std::string::npos);
  ClockState synced;
  synced.unsynchronized = false;
  EXPECT_EQ(CheckClock(synced, true).severity, Severity::kOk);
  // The real kernel answers (synchronized or not depends on the machine).
  auto real = ReadClockState();
  ASSERT_TRUE(real) << real.error().ToString();
  EXPECT_GE(real->max_error_us, 0);
}

// A port that was just bound and closed on loopback: nothing listens there.
std::uint16_t ClosedLoopbackPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

TEST(Preflight, ServerUnreachableOnAClosedPortReachableWhenListening) {
  const std::uint16_t closed = ClosedLoopbackPort();
  const Status down = TcpConnect("127.0.0.1", closed, Milliseconds(500));
  ASSERT_FALSE(down);
  EXPECT_EQ(down.error().code, ErrorCode::kUnavailable) << down.error().ToString();
  const Finding f = CheckServerReachable("127.0.0.1", closed, down);
  EXPECT_EQ(f.severity, Severity::kError);
  EXPECT_NE(f.message.find("127.0.0.1:" + std::to_string(closed)), std::string::npos) << f.message;
  EXPECT_NE(f.fix.find("client.env"), std::string::npos);

  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const Status up = TcpConnect("localhost", ntohs(a.sin_port), Milliseconds(500));
  EXPECT_TRUE(up) << up.error().ToString();
  EXPECT_EQ(CheckServerReachable("localhost", ntohs(a.sin_port), up).severity, Severity::kOk);
  ::close(fd);

  EXPECT_FALSE(TcpConnect("no-such-host.invalid", 7700, Milliseconds(200)));
}

TEST(Preflight, ParseHostPort) {
  auto a = ParseHostPort("10.77.0.1:7700", 1);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->first, "10.77.0.1");
  EXPECT_EQ(a->second, 7700);
  auto b = ParseHostPort("server", 7700);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->second, 7700);
  EXPECT_FALSE(ParseHostPort("", 7700));
  EXPECT_FALSE(ParseHostPort("h:", 7700));
  EXPECT_FALSE(ParseHostPort("h:99999", 7700));
  EXPECT_FALSE(ParseHostPort("h:7x", 7700));
}

TEST(Preflight, WriteSpeedOnARealFolder) {
  const fs::path dir = TempDir("speed");
  auto speed = MeasureSyncedWriteSpeed(dir.string(), 4 * kMiB);
  ASSERT_TRUE(speed) << speed.error().ToString();
  EXPECT_GT(*speed, 0);
  EXPECT_TRUE(fs::is_empty(dir)) << "the test file must not stay behind";
  EXPECT_FALSE(MeasureSyncedWriteSpeed((dir / "missing").string(), kMiB));
  EXPECT_FALSE(MeasureSyncedWriteSpeed(dir.string(), 0));
  fs::remove_all(dir);
}

// The deliberately broken setup: the data root is a 4 MiB tmpfs.
TEST(Preflight, TinyTmpfsDataRootFailsSpaceAndWriteTest) {
  if (::geteuid() != 0) GTEST_SKIP() << "SKIP: mounting a tmpfs needs root";
  const fs::path dir = TempDir("tiny");
  if (::mount("tmpfs", dir.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, "size=4m") != 0) {
    fs::remove_all(dir);
    GTEST_SKIP() << "SKIP: mount tmpfs: " << std::strerror(errno);
  }
  auto free = ReadDiskFree(dir.string());
  ASSERT_TRUE(free) << free.error().ToString();
  EXPECT_LE(free->total_bytes, 4 * kMiB);
  EXPECT_GT(free->free_bytes, 0);
  // Two DV cameras for ten minutes do not fit in 4 MiB.
  const Finding f = CheckDiskSpace(dir.string(), free->free_bytes, 2 * kDvPal, Seconds(600), kMiB);
  EXPECT_EQ(f.severity, Severity::kError) << f.message;
  EXPECT_NE(f.message.find(dir.string()), std::string::npos);
  // Writing more than fits is a clear no-space error, and frees its space again.
  auto speed = MeasureSyncedWriteSpeed(dir.string(), 8 * kMiB);
  ASSERT_FALSE(speed);
  EXPECT_EQ(speed.error().code, ErrorCode::kNoSpace) << speed.error().ToString();
  auto after = ReadDiskFree(dir.string());
  ASSERT_TRUE(after);
  EXPECT_EQ(after->free_bytes, free->free_bytes);
  ASSERT_EQ(::umount(dir.c_str()), 0);
  fs::remove_all(dir);
  EXPECT_FALSE(ReadDiskFree(dir.string()));
}

TEST(Preflight, ReportTextAndExitCode) {
  Report ok;
  ok.Add(CheckCameras(1, 1, {}));
  ok.Add(CheckClock(ClockState{}, false));  // warning only
  EXPECT_EQ(ok.ExitCode(), 0);
  Report bad = ok;
  bad.Add(CheckSocketBuffer(212992, 4 * kMiB, 1));
  EXPECT_EQ(bad.ExitCode(), 1);
  const std::string text = bad.ToText();
  EXPECT_NE(text.find("FAIL socket-buffer: net.core.rmem_max = 212992"), std::string::npos) << text;
  EXPECT_NE(text.find("     fix: sysctl -w"), std::string::npos) << text;
  EXPECT_NE(text.find("WARN clock:"), std::string::npos) << text;
  EXPECT_NE(text.find("3 check(s), 1 failed, 1 warning(s)"), std::string::npos) << text;
}

}  // namespace
}  // namespace swimcap::preflight

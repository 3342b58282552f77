#include "common/preflight/notify.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace swimcap::preflight {
namespace {

// A datagram socket standing in for systemd's notify socket ($NOTIFY_SOCKET).
class FakeSystemd {
 public:
  FakeSystemd() {
    path_ = (std::filesystem::temp_directory_path() / ("swimcap-notify-" + std::to_string(::getpid()))).string();
    ::unlink(path_.c_str());
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    path_.copy(a.sun_path, sizeof a.sun_path - 1);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
  }
  ~FakeSystemd() {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    ::close(fd_);
    ::unlink(path_.c_str());
  }
  // Next message, or "" after `timeout_ms`.
  std::string Receive(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return {};
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  }

 private:
  std::string path_;
  int fd_ = -1;
};

TEST(Notify, WithoutSystemdEverythingIsANoOp) {
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  EXPECT_FALSE(NotifyAvailable());
  EXPECT_TRUE(NotifyReady("x"));
  EXPECT_EQ(WatchdogInterval(), Duration(0));
  WatchdogPinger pinger([] { return true; });
  EXPECT_FALSE(pinger.running());
}

TEST(Notify, ReadyStatusStoppingReachTheSocket) {
  FakeSystemd systemd;
  EXPECT_TRUE(NotifyAvailable());
  ASSERT_TRUE(NotifyReady("session 'pool'\nnodes tcp:7700"));
  EXPECT_EQ(systemd.Receive(1000), "READY=1\nSTATUS=session 'pool' nodes tcp:7700");
  ASSERT_TRUE(NotifyStatus("2 nodes"));
  EXPECT_EQ(systemd.Receive(1000), "STATUS=2 nodes");
  ASSERT_TRUE(NotifyReloading());
  EXPECT_EQ(systemd.Receive(1000), "RELOADING=1");
  ASSERT_TRUE(NotifyStopping());
  EXPECT_EQ(systemd.Receive(1000), "STOPPING=1");
}

TEST(Notify, WatchdogPingsWhileHealthyAndStopsWhenNot) {
  FakeSystemd systemd;
  ::setenv("WATCHDOG_USEC", "100000", 1);  // WatchdogSec=100ms
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  EXPECT_EQ(WatchdogInterval(), Milliseconds(100));
  std::atomic<bool> healthy{true};
  WatchdogPinger pinger([&] { return healthy.load(); });
  ASSERT_TRUE(pinger.running());
  for (int i = 0; i < 3; ++i) EXPECT_EQ(systemd.Receive(2000), "WATCHDOG=1") << "ping " << i;
  healthy = false;
  // Drain a ping that may have been in flight, then silence: systemd would restart us.
  (void)systemd.Receive(200);
  EXPECT_EQ(systemd.Receive(400), "");
  pinger.Stop();
  EXPECT_FALSE(pinger.running());
  pinger.Stop();  // idempotent
}

TEST(Notify, WatchdogForAnotherPidIsNotOurs) {
  FakeSystemd systemd;
  ::setenv("WATCHDOG_USEC", "100000", 1);
  ::setenv("WATCHDOG_PID", "1", 1);
  EXPECT_EQ(WatchdogInterval(), Duration(0));
}

}  // namespace
}  // namespace swimcap::preflight

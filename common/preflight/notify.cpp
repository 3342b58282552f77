#include "common/preflight/notify.h"

#include <systemd/sd-daemon.h>

#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

namespace swimcap::preflight {
namespace {

// Newlines would split one STATUS into separate (unknown) assignments.
std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

Status Send(const std::string& message) {
  const int rc = sd_notify(0, message.c_str());
  if (rc < 0) {
    return MakeError(ErrorCode::kIo, "sd_notify({}): {}", message.substr(0, message.find('\n')), std::strerror(-rc));
  }
  return OkStatus();
}

}  // namespace

bool NotifyAvailable() { return std::getenv("NOTIFY_SOCKET") != nullptr; }

Status NotifyReady(const std::string& status) { return Send("READY=1\nSTATUS=" + OneLine(status)); }
Status NotifyStatus(const std::string& status) { return Send("STATUS=" + OneLine(status)); }
Status NotifyStopping() { return Send("STOPPING=1"); }
Status NotifyReloading() { return Send("RELOADING=1"); }

Duration WatchdogInterval() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) <= 0) return Duration(0);
  return Microseconds(static_cast<std::int64_t>(usec));
}

WatchdogPinger::WatchdogPinger(std::function<bool()> healthy) : healthy_(std::move(healthy)) {
  const Duration interval = WatchdogInterval();
  if (interval <= Duration(0)) return;
  // Half the interval (sd_watchdog_enabled(3) recommends it): one late ping is not a restart.
  thread_ = std::thread([this, period = interval / 2] { Run(period); });
}

WatchdogPinger::~WatchdogPinger() { Stop(); }

void WatchdogPinger::Stop() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void WatchdogPinger::Run(Duration period) {
  std::unique_lock lock(mutex_);
  while (!stop_) {
    lock.unlock();
    const bool ok = healthy_();
    if (ok) (void)Send("WATCHDOG=1");
    lock.lock();
    cv_.wait_for(lock, period, [this] { return stop_; });
  }
}

}  // namespace swimcap::preflight

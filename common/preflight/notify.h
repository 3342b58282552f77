// systemd service notification (sd_notify(3), Type=notify units in deploy/systemd/).
// Every call is a no-op returning OK when the process was not started by systemd
// (NOTIFY_SOCKET unset), so daemons call them unconditionally.
//
//   preflight::NotifyReady("session 'pool' nodes tcp:7700");
//   preflight::WatchdogPinger watchdog([&] { return server.Healthy(); });
//   ...
//   preflight::NotifyStopping();
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::preflight {

/// True when NOTIFY_SOCKET is set (started by systemd with Type=notify).
bool NotifyAvailable();
/// READY=1 plus STATUS=<status>: the unit becomes "active (running)".
Status NotifyReady(const std::string& status);
/// STATUS=<status>: shown by `systemctl status`.
Status NotifyStatus(const std::string& status);
/// STOPPING=1: the daemon is shutting down on purpose.
Status NotifyStopping();
/// RELOADING=1 (before re-reading the config on SIGHUP); follow with NotifyReady.
Status NotifyReloading();

/// The keep-alive period systemd expects (WatchdogSec= of the unit, via sd_watchdog_enabled),
/// or zero when the watchdog is off for this process.
Duration WatchdogInterval();

/// Sends WATCHDOG=1 every half WatchdogInterval() from its own thread while `healthy()`
/// returns true. When it returns false the pings stop and systemd restarts the unit after
/// WatchdogSec (Restart=on-failure). Does nothing (no thread) when the watchdog is off.
class WatchdogPinger {
 public:
  explicit WatchdogPinger(std::function<bool()> healthy);
  ~WatchdogPinger();
  WatchdogPinger(const WatchdogPinger&) = delete;
  WatchdogPinger& operator=(const WatchdogPinger&) = delete;
  bool running() const { return thread_.joinable(); }
  /// Stops and joins the thread; idempotent.
  void Stop();

 private:
  void Run(Duration period);

  std::function<bool()> healthy_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;  // guarded by mutex_
  std::thread thread_;
};

}  // namespace swimcap::preflight

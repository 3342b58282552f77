// The operator console's network side: an HTTP/1.1 + WebSocket server (Boost.Beast) on
// console.listen, and a poller that keeps ConsoleState fresh from a ConsoleBackend (status
// and take list every status_period, one thumbnail per camera every preview_period).
// Threads: one io thread (sockets, timers, WebSocket pushes), two workers that run
// ConsoleApi::Handle (it may block on the backend during start/stop), one poller.
// Requests are parsed with the ConsoleOptions limits; every rejection is an HTTP status
// (console_api.h), a WebSocket client frame over the limit or a non-JSON one closes the
// socket with 1009 / 1003; expired logins close with 1008.
#pragma once

#include <cstdint>
#include <memory>

#include "common/result.h"
#include "server/console/console_api.h"
#include "server/console/console_backend.h"
#include "server/console/console_state.h"

namespace swimcap::console {

class ConsoleServer {
 public:
  /// `backend` must outlive the server.
  ConsoleServer(ConsoleOptions options, ConsoleBackend& backend);
  ~ConsoleServer();
  ConsoleServer(const ConsoleServer&) = delete;
  ConsoleServer& operator=(const ConsoleServer&) = delete;

  /// Checks the options, binds console.listen (errors name the address) and starts threads.
  Status Start();
  /// Closes every socket and joins the threads. Idempotent.
  void Stop();
  /// The bound port (useful with port 0).
  std::uint16_t port() const;

  ConsoleState& state();
  ConsoleApi& api();

  struct Impl;  ///< opaque; public only so the .cpp's session classes can name it

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace swimcap::console

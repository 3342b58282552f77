// libFuzzer target: raw bytes -> HTTP request parser -> the full console request handler
// (Host/Origin/auth checks, JSON bodies, query decoding) against a fake backend.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "server/console/console_api.h"
#include "server/console/console_test_fakes.h"

using namespace swimcap::console;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static ConsoleOptions options = [] {
    ConsoleOptions o;
    o.token = "fuzz-console-token-0123";
    o.web_root = "/nonexistent";
    o.max_failed_logins_per_minute = 1 << 30;
    return o;
  }();
  static testing::FakeBackend backend;
  static ConsoleState state(options.state);
  static ConsoleApi api(options, backend, state);
  static const bool primed = [] {
    state.UpdateStatus(*backend.Snapshot(), swimcap::NowMonotonic());
    state.UpdatePreview(*backend.GetPreview("n1/cam0", 320), swimcap::NowMonotonic());
    return true;
  }();
  (void)primed;
  auto parsed = ParseRequest(std::string_view(reinterpret_cast<const char*>(data), size), options);
  if (!parsed.ok) return 0;
  std::string session;
  (void)api.CheckUpgrade(parsed.request, session);
  const Response res = api.Handle(parsed.request);
  // Every answer is a real status with a body that says why.
  if (static_cast<unsigned>(res.result()) < 200 || static_cast<unsigned>(res.result()) > 599) __builtin_trap();
  return 0;
}

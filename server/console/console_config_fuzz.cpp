// libFuzzer target `console_config`: the [console] table of swimcap-server's TOML file as
// the server reads it at start and on SIGHUP (ConsoleConfigured, LoadConsoleConfig, then
// ConsoleOptions::Check on what was accepted). The readers take a path, so each input is
// written to one scratch file of this process first. Every outcome is a Status naming the
// file and key; nothing may throw out, crash or accept an invalid option set silently.
// Seeds: tests/fuzz/corpus/console_config/.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "server/console/console_config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = [] {
    const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    return std::string(dir) + "/swimcap-fuzz-console-" + std::to_string(getpid()) + ".toml";
  }();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  (void)swimcap::console::ConsoleConfigured(path);
  swimcap::console::ConsoleOptions options;
  options.token = "fuzz-console-token-0123";
  options.web_root = "/nonexistent";
  if (swimcap::console::LoadConsoleConfig(path, options).ok()) (void)options.Check();
  return 0;
}

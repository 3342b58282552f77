// libFuzzer target `server_config`: swimcap-server's server.toml reader
// (server/session_server.cpp LoadServerConfig, toml11 directly) and ServerOptions::Check on
// arbitrary bytes. LoadServerConfig reads a path, so each input is written to a memfd and
// read back through /proc/self/fd. Nothing may throw or crash; errors name the file. A
// config that loads and checks keeps the integers the file holds (no silent wrap when an
// int64 from the file is narrowed) and every bound Check promises.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <toml.hpp>

#include "server/session_server.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "server_config: %s\n", what);
    std::abort();
  }
}

int Memfd() {
  static const int fd = memfd_create("server_config_fuzz", 0);
  Require(fd >= 0, "memfd_create failed");
  return fd;
}

// The integer the file holds at table.key, if any.
bool FileInt(const toml::value& root, const char* table, const char* key, std::int64_t& out) {
  if (!root.is_table() || !root.contains(table)) return false;
  const toml::value& t = root.at(table);
  if (!t.is_table() || !t.contains(key) || !t.at(key).is_integer()) return false;
  out = t.at(key).as_integer();
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  const int fd = Memfd();
  Require(ftruncate(fd, 0) == 0, "ftruncate failed");
  Require(pwrite(fd, data, size, 0) == static_cast<ssize_t>(size), "pwrite failed");
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  // F6 (fixed): toml11 read past its buffer on invalid UTF-8 in a literal string;
  // LoadServerConfig now checks the encoding first (config::ReadTomlText).
  server::ServerOptions options;
  const Status loaded = server::LoadServerConfig(path, options);
  if (!loaded.ok()) {
    Require(loaded.error().message.find(path) != std::string::npos, "a load error does not name the file");
    return 0;
  }
  if (!options.Check().ok()) return 0;
  Require(options.trigger_repeats >= 1 && options.trigger_repeats <= 10, "Check passed trigger_repeats outside 1..10");
  Require(!options.trigger_targets.empty(), "Check passed no trigger targets");

  // What the file says, read again with toml11 itself: a narrowed integer must be the same
  // (findings F2/F3, fixed: regression seeds f2_*.toml, f3_*.toml).
  toml::value root;
  try {
    root = toml::parse(path);
  } catch (const std::exception&) {
    Require(false, "LoadServerConfig accepted a file toml11 rejects");
  }
  std::int64_t v = 0;
  if (FileInt(root, "network", "trigger_repeats", v)) Require(v == options.trigger_repeats, "network.trigger_repeats wrapped");
  if (FileInt(root, "session", "first_take_number", v))
    Require(v == static_cast<std::int64_t>(options.first_take_number), "session.first_take_number wrapped");
  if (FileInt(root, "security", "key_id", v))
    Require(v == static_cast<std::int64_t>(options.key_id), "security.key_id wrapped");
  return 0;
}

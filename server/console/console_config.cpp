#include "server/console/console_config.h"

#include <sys/stat.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <openssl/rand.h>
#include <toml.hpp>

#include "common/config.h"

namespace swimcap::console {

namespace {

const toml::value* ConsoleTable(const toml::value& root) {
  if (!root.is_table() || !root.contains("console")) return nullptr;
  return &root.at("console");
}

}  // namespace

Result<bool> ConsoleConfigured(const std::string& path) {
  try {
    auto text = config::ReadTomlText(path);  // UTF-8 checked: toml11 overflows on invalid UTF-8
    if (!text) return text.error();
    std::istringstream stream(*text);
    const auto root = toml::parse(stream, path);
    const auto* t = ConsoleTable(root);
    return t != nullptr && t->is_table() && t->contains("listen");
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {}", path, e.what());
  }
}

Status LoadConsoleConfig(const std::string& path, ConsoleOptions& o) {
  std::string key = "?";
  try {
    auto text = config::ReadTomlText(path);  // UTF-8 checked: toml11 overflows on invalid UTF-8
    if (!text) return text.error();
    std::istringstream stream(*text);
    const auto root = toml::parse(stream, path);
    const auto* t = ConsoleTable(root);
    if (!t) return OkStatus();
    if (!t->is_table()) return MakeError(ErrorCode::kInvalidArgument, "{}: console must be a table", path);
    for (const auto& [k, v] : t->as_table()) {
      key = k;
      if (k == "listen") o.listen = toml::get<std::string>(v);
      else if (k == "token") o.token = toml::get<std::string>(v);
      else if (k == "web_root") o.web_root = toml::get<std::string>(v);
      else if (k == "allowed_hosts") o.allowed_hosts = toml::get<std::vector<std::string>>(v);
      else if (k == "session_ttl_s") o.session_ttl = Seconds(toml::get<std::int64_t>(v));
      else if (k == "expected_nodes") o.state.expected_nodes = toml::get<std::vector<std::string>>(v);
      else if (k == "camera_live_timeout_ms") o.state.camera_live_timeout = Milliseconds(toml::get<std::int64_t>(v));
      else if (k == "max_sync_uncertainty_us") o.state.max_sync_uncertainty = Microseconds(toml::get<std::int64_t>(v));
      else if (k == "low_disk_minutes") o.state.low_disk_time = Seconds(60 * toml::get<std::int64_t>(v));
      else if (k == "low_disk_mib") o.state.low_disk_bytes = static_cast<std::uint64_t>(toml::get<std::int64_t>(v)) << 20;
      else if (k == "notes_file") o.state.notes_file = toml::get<std::string>(v);
      else if (k == "preview_period_ms") o.preview_period = Milliseconds(toml::get<std::int64_t>(v));
      else return MakeError(ErrorCode::kInvalidArgument, "{}: unknown key console.{}", path, k);
    }
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: console.{}: {}", path, key, e.what());
  }
  return OkStatus();
}

Status ResolveConsoleToken(ConsoleOptions& o, const std::string& state_dir, bool& created) {
  created = false;
  if (!o.token.empty()) return OkStatus();
  const std::string path = state_dir + "/console.token";
  if (std::ifstream in(path); in) {
    std::getline(in, o.token);
    if (o.token.size() < 16) return MakeError(ErrorCode::kInvalidArgument, "{}: token shorter than 16 characters", path);
    return OkStatus();
  }
  std::array<unsigned char, 18> raw{};
  if (RAND_bytes(raw.data(), static_cast<int>(raw.size())) != 1) {
    return MakeError(ErrorCode::kInternal, "RAND_bytes failed: cannot make a console token");
  }
  static const char* alphabet = "abcdefghijkmnpqrstuvwxyz23456789";  // no 0/o/1/l: typed on a tablet
  std::string token;
  for (unsigned char b : raw) token.push_back(alphabet[b % 32]);
  std::error_code ec;
  std::filesystem::create_directories(state_dir, ec);
  {
    std::ofstream out(path, std::ios::trunc);
    if (!out) return MakeError(ErrorCode::kIo, "cannot write {}", path);
    out << token << '\n';
  }
  ::chmod(path.c_str(), 0600);
  o.token = token;
  created = true;
  return OkStatus();
}

}  // namespace swimcap::console

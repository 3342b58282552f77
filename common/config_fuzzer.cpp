// libFuzzer target `config`: TOML parsing plus a representative schema read (every getter
// kind, arrays of tables, string maps, unknown-key check) on arbitrary bytes. Nothing may
// throw or crash; every outcome is a Result.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/config.h"

namespace {
enum class Mode { kScheduled, kImmediate };
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  using namespace swimcap::config;
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto reader = ConfigReader::FromString(text, "fuzz.toml");
  if (!reader.ok()) return 0;
  (void)reader->Require<std::string>("node.name");
  (void)reader->Get<std::uint16_t>("node.port", 7700, {1024, {}});
  (void)reader->Get<double>("camera.exposure_ms", 10.0, {0.01, 1000.0});
  (void)reader->Get<bool>("camera.previews", true);
  (void)reader->Get<Duration>("trigger.lead", Milliseconds(250), {Duration(0), Seconds(5)});
  (void)reader->GetEnum("trigger.mode", Mode::kScheduled,
                        {{"scheduled", Mode::kScheduled}, {"immediate", Mode::kImmediate}});
  (void)reader->GetList<std::string>("server.hosts", {});
  (void)reader->GetList<std::int64_t>("server.ports", {}, {0, 65535});
  ConfigTable disk = reader->Table("disk");
  (void)disk.Get<std::int64_t>("min_free_mb", 1024, {0, {}});
  for (const std::string& key : disk.Keys()) (void)disk.Has(key);
  for (ConfigTable camera : reader->Tables("cameras")) {
    (void)camera.Require<std::string>("backend");
    (void)camera.Get<int>("fps", 25, {1, 240});
    (void)camera.GetStringMap("options");
    if (camera.Has("width")) camera.Fail("width", "checked");
  }
  (void)reader->ok();
  (void)reader->Finish();
  return 0;
}

// libFuzzer: frames.csv parser must reject any input with an error, never crash, and
// re-parse what it formats to the same records.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "capture/recording/sidecar/frames_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::capture::recording;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto parsed = ParseFramesCsv(text, "fuzz.csv");
  if (!parsed.ok()) return 0;
  std::string again = std::string(FramesCsvHeader()) + "\n";
  for (const auto& r : parsed->records) again += FormatFrameRecord(r);
  auto reparsed = ParseFramesCsv(again, "again.csv");
  if (!reparsed.ok() || reparsed->records != parsed->records) std::abort();
  return 0;
}

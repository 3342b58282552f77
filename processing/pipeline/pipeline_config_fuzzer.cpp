// libFuzzer target `pipeline_config`: pipeline.toml mapping (ParsePipelineConfig) and the
// stage record reader (StageRecord::FromJson) on arbitrary bytes. Bad input must end in
// InputError / OptionsError with a message, never in a crash or another exception.
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_options.h"
#include "processing/pipeline/stage_record.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap::processing;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)pipeline::ParsePipelineConfig(text, "fuzz.toml", "/base");
  } catch (const InputError&) {
  } catch (const OptionsError&) {
  }
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_discarded()) {
    try {
      (void)pipeline::StageRecord::FromJson(j, "fuzz.json").OutputsDigest();
    } catch (const InputError&) {
    }
  }
  return 0;
}

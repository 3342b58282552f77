// libFuzzer target `control_decoder`: the operator control channel of swimcap-server
// (server/control_channel.h) — 4-byte big-endian length + JSON body — as the server reads
// it from any local client *before* the token is checked: ControlDecoder fed in chunks
// whose sizes come from the input, every decoded message re-encoded and decoded again
// (must round-trip), and the constant-time token compare on the message's "token".
// The decoder must stay failed after an error and never allocate beyond its limit.
// Seeds: tests/fuzz/corpus/control_decoder/.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "server/control_channel.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using swimcap::server::ControlDecoder;
  if (size < 1) return 0;
  // Byte 0: chunk size for feeding (1..256), so split headers and bodies are exercised.
  const std::size_t chunk = static_cast<std::size_t>(data[0]) + 1;
  std::span<const std::uint8_t> rest(data + 1, size - 1);
  ControlDecoder decoder;
  bool failed = false;
  for (std::size_t at = 0; at < rest.size(); at += chunk) {
    const auto piece = rest.subspan(at, std::min(chunk, rest.size() - at));
    const auto st = decoder.Feed(piece);
    if (failed && st.ok()) std::abort();  // sticky error
    if (!st.ok()) {
      if (st.error().message.empty()) std::abort();
      failed = true;
    }
    while (auto msg = decoder.Next()) {
      const auto frame = swimcap::server::EncodeControlFrame(*msg);
      ControlDecoder again;
      if (!again.Feed(frame).ok()) std::abort();
      auto back = again.Next();
      if (!back || *back != *msg) std::abort();
      if (msg->is_object() && msg->contains("token") && (*msg)["token"].is_string()) {
        (void)swimcap::server::TokenMatches("fuzz-control-token-0123", (*msg)["token"].get<std::string>());
      }
    }
  }
  if (decoder.failed() != failed) std::abort();
  return 0;
}

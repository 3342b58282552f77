// libFuzzer target: arbitrary packet streams into the DIF assembler. Each input byte
// pair (control, n) starts a packet of n DIF blocks (0..7) plus control-chosen stray bytes,
// a reported drop count, then the payload bytes that follow. Invariant: whatever comes in,
// every frame handed out has the size its system says and passes CheckDvFrame (damaged
// frames are made structurally valid, never short).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "capture/backends/dv1394/dif_frame_assembler.h"

using swimcap::capture::dv1394::AssembledDvFrame;
using swimcap::capture::dv1394::CheckDvFrame;
using swimcap::capture::dv1394::DifFrameAssembler;
using swimcap::capture::dv1394::DvFrameBytes;
using swimcap::capture::dv1394::kDifBlockBytes;

namespace {
void Verify(const std::vector<AssembledDvFrame>& frames) {
  for (const auto& f : frames) {
    if (f.data.size() != DvFrameBytes(f.system)) std::abort();
    const std::string problem = CheckDvFrame(f.data);
    if (!problem.empty()) {
      std::fprintf(stderr, "assembled frame fails CheckDvFrame: %s\n", problem.c_str());
      std::abort();
    }
    if (f.damaged == f.damage.empty()) std::abort();  // a damaged frame always says why
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  DifFrameAssembler assembler;
  std::vector<AssembledDvFrame> frames;
  std::size_t pos = 0;
  std::int64_t t = 0;
  while (pos + 2 <= size) {
    const std::uint8_t control = data[pos];
    const std::size_t blocks = data[pos + 1] & 7;
    pos += 2;
    std::size_t len = blocks * kDifBlockBytes + ((control & 0x80) ? (control & 0x0F) : 0);
    if (len > size - pos) len = size - pos;
    const unsigned dropped = (control >> 4) & 3;
    t += (control & 0x40) ? 40000000 : 133333;
    assembler.Push(std::span<const std::uint8_t>(data + pos, len), dropped,
                   swimcap::MonotonicTime::FromNs(t), &frames);
    pos += len;
    Verify(frames);
    frames.clear();
  }
  assembler.Flush(&frames);
  Verify(frames);
  return 0;
}

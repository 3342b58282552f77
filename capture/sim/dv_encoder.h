// PAL DV encoding through libavcodec's dvvideo encoder, so the DV path of capture and
// processing runs on real DIF frames: 720x576 yuv420p, 25 fps, interlaced, bottom field
// first (the field order is written into the frame's VAUX so decoders report "bb").
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/result.h"

namespace swimcap::sim {

class DvEncoder {
 public:
  /// One DIF frame of PAL DV is exactly this many bytes (12 DIF sequences x 150 blocks x 80).
  static constexpr std::size_t kPalFrameBytes = 144000;
  static constexpr int kWidth = 720;
  static constexpr int kHeight = 576;

  static Result<std::unique_ptr<DvEncoder>> Create();
  ~DvEncoder();
  DvEncoder(const DvEncoder&) = delete;
  DvEncoder& operator=(const DvEncoder&) = delete;

  /// Encodes one tightly packed yuv420p 720x576 frame (Y, then U, then V planes) whose rows
  /// hold two fields, bottom field captured first.
  Result<std::vector<std::uint8_t>> Encode(const std::vector<std::uint8_t>& yuv420p);

 private:
  struct State;
  explicit DvEncoder(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

/// Decodes one DIF frame to tightly packed yuv420p (tests and previews), with the field
/// order the decoder reports (true = top field first).
struct DecodedDv {
  int width = 0;
  int height = 0;
  bool interlaced = false;
  bool top_field_first = false;
  std::vector<std::uint8_t> yuv420p;
};
Result<DecodedDv> DecodeDvFrame(const std::vector<std::uint8_t>& dif);

}  // namespace swimcap::sim

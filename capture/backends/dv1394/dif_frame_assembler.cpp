#include "capture/backends/dv1394/dif_frame_assembler.h"

#include <algorithm>
#include <cstring>

#include <fmt/format.h>

namespace swimcap::capture::dv1394 {

namespace {

constexpr int kSectionBlocks[5] = {1, 2, 3, 9, 135};  // header, subcode, VAUX, audio, video
constexpr std::size_t kMaxDamageNotes = 4;            // keep reasons readable

DvSystem SystemFromHeader(const std::uint8_t* header_block) {
  return (header_block[3] & 0x80) != 0 ? DvSystem::k625_50 : DvSystem::k525_60;
}

void WriteFillerBlock(std::uint8_t* block, const DifBlockId& id) {
  // ID0: SCT, reserved bit 1, arbitrary bits all 1. ID1: Dseq, FSC 0, reserved 111.
  block[0] = static_cast<std::uint8_t>((static_cast<unsigned>(id.section) << 5) | 0x1F);
  block[1] = static_cast<std::uint8_t>((id.sequence << 4) | 0x07);
  block[2] = static_cast<std::uint8_t>(id.block);
  // 0xFF is "no information" in packs; in a video block it gives STA = 1111 (error,
  // conceal this macro block), which DV decoders honour.
  std::memset(block + 3, 0xFF, kDifBlockBytes - 3);
}

std::string DescribeId(const DifBlockId& id) {
  return fmt::format("{} block {} of DIF sequence {}", DifSectionName(id.section), id.block,
                     id.sequence);
}

}  // namespace

const char* DvSystemName(DvSystem system) {
  return system == DvSystem::k625_50 ? "625/50 (PAL)" : "525/60 (NTSC)";
}

const char* DifSectionName(DifSection section) {
  switch (section) {
    case DifSection::kHeader: return "header";
    case DifSection::kSubcode: return "subcode";
    case DifSection::kVaux: return "VAUX";
    case DifSection::kAudio: return "audio";
    case DifSection::kVideo: return "video";
  }
  return "invalid";
}

std::optional<DifBlockId> ParseDifBlockId(const std::uint8_t* block, std::string* why) {
  const int sct = block[0] >> 5;
  if (sct > 4) {
    if (why) *why = fmt::format("section type {} does not exist (ID bytes {:02x} {:02x} {:02x})",
                                sct, block[0], block[1], block[2]);
    return std::nullopt;
  }
  DifBlockId id;
  id.section = static_cast<DifSection>(sct);
  id.sequence = block[1] >> 4;
  id.channel = (block[1] >> 3) & 1;
  id.block = block[2];
  if (id.block >= kSectionBlocks[sct]) {
    if (why) *why = fmt::format("{} block number {} is outside 0..{}", DifSectionName(id.section),
                                id.block, kSectionBlocks[sct] - 1);
    return std::nullopt;
  }
  return id;
}

int BlockIndexInSequence(DifSection section, int block) {
  switch (section) {
    case DifSection::kHeader: return 0;
    case DifSection::kSubcode: return 1 + block;
    case DifSection::kVaux: return 3 + block;
    case DifSection::kAudio: return 6 + block * 16;
    case DifSection::kVideo: return 6 + (block / 15) * 16 + 1 + block % 15;
  }
  return -1;
}

DifBlockId ExpectedBlockId(int index, int sequence) {
  DifBlockId id;
  id.sequence = sequence;
  if (index == 0) {
    id.section = DifSection::kHeader;
  } else if (index < 3) {
    id.section = DifSection::kSubcode;
    id.block = index - 1;
  } else if (index < 6) {
    id.section = DifSection::kVaux;
    id.block = index - 3;
  } else {
    const int group = (index - 6) / 16;
    const int within = (index - 6) % 16;
    if (within == 0) {
      id.section = DifSection::kAudio;
      id.block = group;
    } else {
      id.section = DifSection::kVideo;
      id.block = group * 15 + within - 1;
    }
  }
  return id;
}

std::string CheckDvFrame(std::span<const std::uint8_t> frame) {
  DvSystem system;
  if (frame.size() == DvFrameBytes(DvSystem::k625_50)) {
    system = DvSystem::k625_50;
  } else if (frame.size() == DvFrameBytes(DvSystem::k525_60)) {
    system = DvSystem::k525_60;
  } else {
    return fmt::format("frame is {} bytes; a DV25 frame is 144000 (625/50) or 120000 (525/60)",
                       frame.size());
  }
  const std::size_t blocks = frame.size() / kDifBlockBytes;
  for (std::size_t i = 0; i < blocks; ++i) {
    const std::uint8_t* block = frame.data() + i * kDifBlockBytes;
    const int sequence = static_cast<int>(i / kDifBlocksPerSequence);
    const DifBlockId want = ExpectedBlockId(static_cast<int>(i % kDifBlocksPerSequence), sequence);
    std::string why;
    auto got = ParseDifBlockId(block, &why);
    if (!got) return fmt::format("block {} (expected {}): {}", i, DescribeId(want), why);
    if (got->section != want.section || got->block != want.block || got->sequence != want.sequence) {
      return fmt::format("block {}: expected {}, found {}", i, DescribeId(want), DescribeId(*got));
    }
    if (got->channel != 0) return fmt::format("block {}: FSC channel 1 (DV50 is not supported)", i);
    if (got->section == DifSection::kHeader && SystemFromHeader(block) != system) {
      return fmt::format("header of DIF sequence {} says {} in a {}-byte frame", sequence,
                         DvSystemName(SystemFromHeader(block)), frame.size());
    }
  }
  return {};
}

void DifFrameAssembler::AddDamage(const std::string& why) {
  current_.damaged = true;
  if (damage_notes_ < kMaxDamageNotes) {
    if (!current_.damage.empty()) current_.damage += "; ";
    current_.damage += why;
  } else if (damage_notes_ == kMaxDamageNotes) {
    current_.damage += "; ...";
  }
  ++damage_notes_;
}

void DifFrameAssembler::DiscardBlock() {
  ++discarded_since_frame_;
  ++stats_.blocks_discarded;
}

void DifFrameAssembler::StartFrame(DvSystem system, MonotonicTime arrival) {
  const std::size_t blocks_per_frame = DvFrameBytes(system) / kDifBlockBytes;
  // Frames we could not assemble since the previous one: from the blocks thrown away
  // while resynchronizing (rounded: a few stray blocks are not a frame), and from the time
  // since the previous header (DV runs at exactly 25 or 30000/1001 frames/s).
  std::uint64_t lost = (discarded_since_frame_ + blocks_per_frame / 2) / blocks_per_frame;
  if (last_frame_start_.valid() && arrival.valid() && last_system_ == system) {
    const Duration period = system == DvSystem::k625_50 ? FramePeriod(25, 1) : FramePeriod(30000, 1001);
    const std::int64_t elapsed = (arrival - last_frame_start_).count();
    const std::int64_t frames = (elapsed + period.count() / 2) / period.count();
    if (frames > 1) lost = std::max<std::uint64_t>(lost, static_cast<std::uint64_t>(frames - 1));
  }
  pending_lost_frames_ += static_cast<std::uint32_t>(std::min<std::uint64_t>(lost, 0xFFFFFFFFu));
  stats_.frames_lost += lost;
  discarded_since_frame_ = 0;

  assembling_ = true;
  current_ = AssembledDvFrame{};
  current_.system = system;
  current_.first_packet_time = arrival;
  current_.data.assign(DvFrameBytes(system), 0);
  filled_.assign(blocks_per_frame, false);
  filled_count_ = 0;
  damage_notes_ = 0;
  last_system_ = system;
  last_frame_start_ = arrival;
}

void DifFrameAssembler::FinishFrame(std::vector<AssembledDvFrame>* out) {
  const std::size_t total = filled_.size();
  const std::size_t missing = total - filled_count_;
  if (missing > 0) {
    std::size_t first = 0;
    while (first < total && filled_[first]) ++first;
    const DifBlockId first_id = ExpectedBlockId(static_cast<int>(first % kDifBlocksPerSequence),
                                                static_cast<int>(first / kDifBlocksPerSequence));
    // Put the reason for the gap first: it is what the operator needs.
    std::string note = fmt::format("{} of {} DIF blocks missing (first: {})", missing, total,
                                   DescribeId(first_id));
    current_.damage = current_.damage.empty() ? note : note + "; " + current_.damage;
    current_.damaged = true;
    for (std::size_t i = 0; i < total; ++i) {
      if (filled_[i]) continue;
      std::uint8_t* block = current_.data.data() + i * kDifBlockBytes;
      const DifBlockId id = ExpectedBlockId(static_cast<int>(i % kDifBlocksPerSequence),
                                            static_cast<int>(i / kDifBlocksPerSequence));
      WriteFillerBlock(block, id);
      if (id.section == DifSection::kHeader) {
        // A filler header must say the frame's own system (0xFF would say 625/50 in a
        // 525/60 frame) and carry its application IDs: copy them from DIF sequence 0's
        // header, which every frame has (it is what started the frame).
        std::memcpy(block + 3, current_.data.data() + 3, kDifBlockBytes - 3);
      }
    }
  }
  current_.blocks_missing = static_cast<std::uint32_t>(missing);
  current_.frames_lost_before = pending_lost_frames_;
  pending_lost_frames_ = 0;
  if (current_.damaged) {
    ++stats_.frames_damaged;
  } else {
    ++stats_.frames_complete;
  }
  out->push_back(std::move(current_));
  current_ = AssembledDvFrame{};
  assembling_ = false;
}

void DifFrameAssembler::PushBlock(const std::uint8_t* block, MonotonicTime arrival,
                                  std::vector<AssembledDvFrame>* out) {
  std::string why;
  const auto id = ParseDifBlockId(block, &why);
  if (!id) {
    if (assembling_) {
      AddDamage(fmt::format("invalid DIF block: {}", why));
    } else {
      DiscardBlock();
    }
    return;
  }
  if (id->section == DifSection::kHeader && (block[3] & 0x3F) != 0x3F) {
    // Header byte 3: DSF, a zero bit, six reserved one bits. The same test FFmpeg's DV
    // demuxer uses to find frame starts; a block of zeros is not a header.
    if (assembling_) {
      AddDamage(fmt::format("header block of DIF sequence {} has byte 3 = {:02x} (reserved bits not set)",
                            id->sequence, block[3]));
    } else {
      DiscardBlock();
    }
    return;
  }
  if (id->section == DifSection::kHeader && id->sequence == 0 && id->channel == 0) {
    if (assembling_) FinishFrame(out);
    StartFrame(SystemFromHeader(block), arrival);
  } else if (!assembling_) {
    DiscardBlock();
    return;
  }
  if (id->channel != 0) {
    AddDamage(fmt::format("{} has FSC channel 1 (DV50 is not supported)", DescribeId(*id)));
    return;
  }
  if (id->sequence >= DifSequences(current_.system)) {
    AddDamage(fmt::format("{}: DIF sequence {} does not exist in {}", DescribeId(*id), id->sequence,
                          DvSystemName(current_.system)));
    return;
  }
  if (id->section == DifSection::kHeader && SystemFromHeader(block) != current_.system) {
    AddDamage(fmt::format("header of DIF sequence {} says {} in a {} frame", id->sequence,
                          DvSystemName(SystemFromHeader(block)), DvSystemName(current_.system)));
    return;
  }
  const std::size_t position = static_cast<std::size_t>(id->sequence) * kDifBlocksPerSequence +
                               static_cast<std::size_t>(BlockIndexInSequence(id->section, id->block));
  if (filled_[position]) {
    AddDamage(fmt::format("duplicate {}", DescribeId(*id)));
    return;
  }
  std::memcpy(current_.data.data() + position * kDifBlockBytes, block, kDifBlockBytes);
  filled_[position] = true;
  if (++filled_count_ == filled_.size()) FinishFrame(out);
}

void DifFrameAssembler::Push(std::span<const std::uint8_t> payload, unsigned packets_lost_before,
                             MonotonicTime arrival, std::vector<AssembledDvFrame>* out) {
  if (packets_lost_before > 0) {
    stats_.packets_lost_reported += packets_lost_before;
    if (assembling_) {
      AddDamage(fmt::format("bus reported {} packet(s) lost", packets_lost_before));
    } else {
      discarded_since_frame_ += std::uint64_t{packets_lost_before} * kDifBlocksPerPacket;
    }
  }
  if (payload.empty()) return;  // CIP packets without data fill the bus between frames
  ++stats_.packets;
  const std::size_t whole = payload.size() / kDifBlockBytes;
  for (std::size_t i = 0; i < whole; ++i) {
    PushBlock(payload.data() + i * kDifBlockBytes, arrival, out);
  }
  if (payload.size() % kDifBlockBytes != 0) {
    const std::string why = fmt::format("packet of {} bytes is not a whole number of 80-byte DIF blocks",
                                        payload.size());
    if (assembling_) {
      AddDamage(why);
    } else {
      DiscardBlock();
    }
  }
}

void DifFrameAssembler::Flush(std::vector<AssembledDvFrame>* out) {
  if (assembling_) FinishFrame(out);
}

}  // namespace swimcap::capture::dv1394

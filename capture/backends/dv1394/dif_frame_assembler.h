// DV (IEC 61834 / SMPTE 314M DV25) DIF frames from the packets a FireWire bus delivers.
//
// A DV frame is N DIF sequences (10 for 525/60 "NTSC", 12 for 625/50 "PAL") of 150 DIF
// blocks of 80 bytes: 1 header, 2 subcode, 3 VAUX, then 9 x (1 audio + 15 video). Every
// block starts with a 3-byte ID: section type (SCT, byte 0 bits 7-5: 0 header, 1 subcode,
// 2 VAUX, 3 audio, 4 video), DIF sequence number (byte 1 bits 7-4), FSC channel (byte 1
// bit 3) and block number within its section (byte 2). The header block says the system
// (byte 3 bit 7, DSF: 0 = 525/60, 1 = 625/50). IEC 61883-2 carries 6 blocks (480 bytes) in
// each CIP packet, with empty packets in between; the bus may lose packets.
//
// The assembler checks every block's ID against the position it must have, places it
// there, and hands out whole frames. Complete frames are the received bytes untouched.
// A frame with missing, misplaced, duplicate or invalid blocks is still handed out at full
// size (missing blocks become ID + 0xFF filler, which DV decoders conceal), marked damaged
// with a reason. After lost packets it resynchronizes at the next frame header (the header
// block of DIF sequence 0) and counts the frames it could not assemble.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/time.h"

namespace swimcap::capture::dv1394 {

inline constexpr std::size_t kDifBlockBytes = 80;
inline constexpr std::size_t kDifBlocksPerSequence = 150;
inline constexpr std::size_t kDifSequenceBytes = kDifBlockBytes * kDifBlocksPerSequence;  // 12000
inline constexpr std::size_t kDifBlocksPerPacket = 6;  ///< IEC 61883-2 SD-DVCR source packet
inline constexpr std::size_t kPacketPayloadBytes = kDifBlockBytes * kDifBlocksPerPacket;  // 480

enum class DvSystem : std::uint8_t { k525_60, k625_50 };
const char* DvSystemName(DvSystem system);  ///< "525/60 (NTSC)", "625/50 (PAL)"
constexpr int DifSequences(DvSystem s) { return s == DvSystem::k625_50 ? 12 : 10; }
constexpr std::size_t DvFrameBytes(DvSystem s) {
  return static_cast<std::size_t>(DifSequences(s)) * kDifSequenceBytes;  // 144000 / 120000
}

enum class DifSection : std::uint8_t { kHeader = 0, kSubcode = 1, kVaux = 2, kAudio = 3, kVideo = 4 };
const char* DifSectionName(DifSection section);

struct DifBlockId {
  DifSection section = DifSection::kHeader;
  int sequence = 0;  ///< DIF sequence number within the frame
  int channel = 0;   ///< FSC: 0 for DV25
  int block = 0;     ///< block number within its section (DBN)
};

/// Parses a block's 3-byte ID; nullopt (with `why`) for a section type that does not exist
/// or a block number outside its section.
std::optional<DifBlockId> ParseDifBlockId(const std::uint8_t* block, std::string* why);

/// Index of the block (0..149) within its DIF sequence, from the section and DBN.
int BlockIndexInSequence(DifSection section, int block);
/// The ID a block at index 0..149 of a DIF sequence must carry.
DifBlockId ExpectedBlockId(int index_in_sequence, int sequence);

/// Checks a whole frame already in memory (e.g. read from a .dv file): size, every block
/// ID in its place, one system throughout. Empty string = valid, else the first problem.
std::string CheckDvFrame(std::span<const std::uint8_t> frame);

struct AssembledDvFrame {
  std::vector<std::uint8_t> data;  ///< DvFrameBytes(system) bytes
  DvSystem system = DvSystem::k625_50;
  bool damaged = false;
  std::string damage;              ///< why, when damaged ("12 of 1800 blocks missing; ...")
  std::uint32_t frames_lost_before = 0;  ///< frames that could not be assembled before this one
  MonotonicTime first_packet_time;       ///< arrival of the packet holding the frame header
  std::uint32_t blocks_missing = 0;
};

struct DifAssemblerStats {
  std::uint64_t frames_complete = 0;
  std::uint64_t frames_damaged = 0;
  std::uint64_t frames_lost = 0;          ///< estimated from blocks discarded while resyncing
  std::uint64_t packets = 0;              ///< non-empty packets seen
  std::uint64_t packets_lost_reported = 0;///< what the bus layer said it dropped
  std::uint64_t blocks_discarded = 0;     ///< blocks seen while waiting for a frame header
};

class DifFrameAssembler {
 public:
  DifFrameAssembler() = default;

  /// One isochronous packet's payload (a multiple of 80 bytes; empty packets are fine).
  /// `packets_lost_before`: what the bus layer reports it dropped just before this one
  /// (libiec61883's `dropped`). Finished frames are appended to `out`.
  void Push(std::span<const std::uint8_t> payload, unsigned packets_lost_before,
            MonotonicTime arrival, std::vector<AssembledDvFrame>* out);

  /// End of stream: a frame in progress is handed out (damaged if incomplete).
  void Flush(std::vector<AssembledDvFrame>* out);

  const DifAssemblerStats& stats() const { return stats_; }
  /// The system of the last frame header seen (nullopt before the first).
  std::optional<DvSystem> system() const { return last_system_; }

 private:
  void StartFrame(DvSystem system, MonotonicTime arrival);
  void FinishFrame(std::vector<AssembledDvFrame>* out);
  void AddDamage(const std::string& why);
  void PushBlock(const std::uint8_t* block, MonotonicTime arrival, std::vector<AssembledDvFrame>* out);
  void DiscardBlock();

  bool assembling_ = false;
  AssembledDvFrame current_;
  std::vector<bool> filled_;
  std::size_t filled_count_ = 0;
  std::size_t damage_notes_ = 0;
  std::optional<DvSystem> last_system_;
  MonotonicTime last_frame_start_;
  std::uint64_t discarded_since_frame_ = 0;  // blocks, for the lost-frame estimate
  std::uint32_t pending_lost_frames_ = 0;
  DifAssemblerStats stats_;
};

}  // namespace swimcap::capture::dv1394

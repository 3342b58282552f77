// The DIF assembler fed real DV: frames made by libavcodec's dvvideo encoder (PAL 720x576
// 4:2:0 and NTSC 720x480 4:1:1), cut into the 480-byte packets IEC 61883-2 carries, with
// empty packets between, then with packets lost, damaged, duplicated and truncated.
// ffprobe (an independent reader) checks that what comes out decodes.
#include "capture/backends/dv1394/dif_frame_assembler.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/frame.h>
#include <libavutil/imgutils.h>
}

namespace swimcap::capture::dv1394 {
namespace {

/// Encodes `count` frames of a moving pattern; each packet is one whole DIF frame.
std::vector<std::vector<std::uint8_t>> EncodeDv(DvSystem system, int count) {
  const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_DVVIDEO);
  EXPECT_NE(codec, nullptr);
  if (codec == nullptr) return {};
  AVCodecContext* ctx = avcodec_alloc_context3(codec);
  const bool pal = system == DvSystem::k625_50;
  ctx->width = 720;
  ctx->height = pal ? 576 : 480;
  ctx->pix_fmt = pal ? AV_PIX_FMT_YUV420P : AV_PIX_FMT_YUV411P;
  ctx->time_base = pal ? AVRational{1, 25} : AVRational{1001, 30000};
  ctx->framerate = pal ? AVRational{25, 1} : AVRational{30000, 1001};
  ctx->sample_aspect_ratio = pal ? AVRational{16, 15} : AVRational{8, 9};
  std::vector<std::vector<std::uint8_t>> out;
  if (avcodec_open2(ctx, codec, nullptr) < 0) {
    ADD_FAILURE() << "avcodec_open2(dvvideo) failed";
    avcodec_free_context(&ctx);
    return out;
  }
  AVFrame* frame = av_frame_alloc();
  frame->format = ctx->pix_fmt;
  frame->width = ctx->width;
  frame->height = ctx->height;
  EXPECT_GE(av_frame_get_buffer(frame, 0), 0);
  AVPacket* packet = av_packet_alloc();
  auto drain = [&] {
    while (avcodec_receive_packet(ctx, packet) == 0) {
      out.emplace_back(packet->data, packet->data + packet->size);
      av_packet_unref(packet);
    }
  };
  for (int n = 0; n < count; ++n) {
    EXPECT_GE(av_frame_make_writable(frame), 0);
    for (int p = 0; p < 3; ++p) {
      const int h = p == 0 ? frame->height : (pal ? frame->height / 2 : frame->height);
      const int w = p == 0 ? frame->width : (pal ? frame->width / 2 : frame->width / 4);
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          frame->data[p][y * frame->linesize[p] + x] =
              static_cast<std::uint8_t>(p == 0 ? (x + y + 7 * n) & 0xFF : 128 + ((x / 8 + n) % 16));
        }
      }
    }
    frame->pts = n;
    EXPECT_GE(avcodec_send_frame(ctx, frame), 0);
    drain();
  }
  avcodec_send_frame(ctx, nullptr);
  drain();
  av_packet_free(&packet);
  av_frame_free(&frame);
  avcodec_free_context(&ctx);
  return out;
}

struct Packet {
  std::vector<std::uint8_t> payload;  // 480 bytes, or empty
  MonotonicTime arrival;
  int frame = 0;
  int index = 0;  // within its frame
};

/// The bus: each frame as 480-byte packets, an empty CIP packet after every 15, on the
/// frame's own clock (40 ms per PAL frame).
std::vector<Packet> Packetize(const std::vector<std::vector<std::uint8_t>>& frames, DvSystem system) {
  std::vector<Packet> packets;
  const Duration period = system == DvSystem::k625_50 ? Milliseconds(40) : FramePeriod(30000, 1001);
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const std::size_t n = frames[f].size() / kPacketPayloadBytes;
    for (std::size_t i = 0; i < n; ++i) {
      Packet p;
      p.payload.assign(frames[f].begin() + static_cast<std::ptrdiff_t>(i * kPacketPayloadBytes),
                       frames[f].begin() + static_cast<std::ptrdiff_t>((i + 1) * kPacketPayloadBytes));
      p.arrival = MonotonicTime::FromNs(1000000000 + static_cast<std::int64_t>(f) * period.count() +
                                        static_cast<std::int64_t>(i) * period.count() / static_cast<std::int64_t>(n));
      p.frame = static_cast<int>(f);
      p.index = static_cast<int>(i);
      packets.push_back(p);
      if (i % 15 == 14) packets.push_back(Packet{{}, p.arrival, p.frame, -1});
    }
  }
  return packets;
}

std::vector<AssembledDvFrame> Feed(const std::vector<Packet>& packets, DifFrameAssembler* assembler) {
  std::vector<AssembledDvFrame> out;
  for (const auto& p : packets) assembler->Push(p.payload, 0, p.arrival, &out);
  assembler->Flush(&out);
  return out;
}

std::string WriteDv(const std::vector<AssembledDvFrame>& frames, const std::string& name) {
  const auto path = std::filesystem::temp_directory_path() /
                    (name + "-" + std::to_string(getpid()) + ".dv");
  std::ofstream f(path, std::ios::binary);
  for (const auto& fr : frames) f.write(reinterpret_cast<const char*>(fr.data.data()), static_cast<std::streamsize>(fr.data.size()));
  return path.string();
}

/// "width,height,frames" as ffprobe decodes the file (empty if ffprobe is missing or
/// fails; its warnings, e.g. about the encoder's empty timecode, go to stderr).
std::string Probe(const std::string& path) {
  const std::string cmd = "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                          "stream=width,height,nb_read_frames -of csv=p=0 '" + path + "' 2>/dev/null";
  std::string result;
  if (FILE* pipe = popen(cmd.c_str(), "r")) {
    char buf[256];
    while (fgets(buf, sizeof buf, pipe)) result += buf;
    pclose(pipe);
  }
  while (!result.empty() && (result.back() == '\n' || result.back() == '\r')) result.pop_back();
  return result;
}

class DvFrames : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    pal_ = new auto(EncodeDv(DvSystem::k625_50, 6));
    ntsc_ = new auto(EncodeDv(DvSystem::k525_60, 3));
  }
  static void TearDownTestSuite() {
    delete pal_;
    delete ntsc_;
  }
  static std::vector<std::vector<std::uint8_t>>* pal_;
  static std::vector<std::vector<std::uint8_t>>* ntsc_;
};
std::vector<std::vector<std::uint8_t>>* DvFrames::pal_ = nullptr;
std::vector<std::vector<std::uint8_t>>* DvFrames::ntsc_ = nullptr;

TEST(DifLayout, BlockIndexRoundTrip) {
  int audio = 0, video = 0;
  for (int i = 0; i < 150; ++i) {
    const DifBlockId id = ExpectedBlockId(i, 3);
    EXPECT_EQ(BlockIndexInSequence(id.section, id.block), i);
    if (id.section == DifSection::kAudio) ++audio;
    if (id.section == DifSection::kVideo) ++video;
  }
  EXPECT_EQ(audio, 9);
  EXPECT_EQ(video, 135);
  EXPECT_EQ(ExpectedBlockId(6, 0).section, DifSection::kAudio);
  EXPECT_EQ(ExpectedBlockId(149, 0).block, 134);
  EXPECT_EQ(DvFrameBytes(DvSystem::k625_50), 144000u);
  EXPECT_EQ(DvFrameBytes(DvSystem::k525_60), 120000u);
}

TEST(DifLayout, BlockIdParsing) {
  const std::uint8_t video[3] = {0x96, 0x57, 134};  // FFmpeg's video ID, sequence 5
  std::string why;
  auto id = ParseDifBlockId(video, &why);
  ASSERT_TRUE(id);
  EXPECT_EQ(id->section, DifSection::kVideo);
  EXPECT_EQ(id->sequence, 5);
  EXPECT_EQ(id->channel, 0);
  EXPECT_EQ(id->block, 134);
  const std::uint8_t bad_section[3] = {0xE0, 0x07, 0};
  EXPECT_FALSE(ParseDifBlockId(bad_section, &why));
  EXPECT_NE(why.find("section type 7"), std::string::npos);
  const std::uint8_t bad_block[3] = {0x76, 0x07, 9};  // audio has 0..8
  EXPECT_FALSE(ParseDifBlockId(bad_block, &why));
  EXPECT_NE(why.find("audio block number 9"), std::string::npos);
}

TEST_F(DvFrames, EncoderOutputIsValidDv) {
  ASSERT_EQ(pal_->size(), 6u);
  for (const auto& f : *pal_) {
    ASSERT_EQ(f.size(), 144000u);
    EXPECT_EQ(CheckDvFrame(f), "");
  }
  ASSERT_EQ(ntsc_->size(), 3u);
  for (const auto& f : *ntsc_) {
    ASSERT_EQ(f.size(), 120000u);
    EXPECT_EQ(CheckDvFrame(f), "");
  }
  auto broken = (*pal_)[0];
  broken[80 * 7] = 0x76;  // a video block claiming to be audio
  EXPECT_NE(CheckDvFrame(broken).find("block 7: expected video block 0"), std::string::npos)
      << CheckDvFrame(broken);
  broken.resize(1000);
  EXPECT_NE(CheckDvFrame(broken).find("1000 bytes"), std::string::npos);
}

TEST_F(DvFrames, CleanStreamIsReassembledByteForByte) {
  DifFrameAssembler assembler;
  const auto frames = Feed(Packetize(*pal_, DvSystem::k625_50), &assembler);
  ASSERT_EQ(frames.size(), pal_->size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_FALSE(frames[i].damaged) << frames[i].damage;
    EXPECT_EQ(frames[i].system, DvSystem::k625_50);
    EXPECT_EQ(frames[i].frames_lost_before, 0u);
    EXPECT_EQ(frames[i].data, (*pal_)[i]) << "frame " << i << " must be written untouched";
    EXPECT_EQ(frames[i].first_packet_time.ns(), 1000000000 + static_cast<std::int64_t>(i) * 40000000);
  }
  EXPECT_EQ(assembler.stats().frames_complete, 6u);
  EXPECT_EQ(assembler.stats().packets, 6u * 300u);
  const std::string path = WriteDv(frames, "swimcap-dif-clean");
  EXPECT_EQ(Probe(path), "720,576,6");
  std::filesystem::remove(path);
}

TEST_F(DvFrames, NtscIsRecognized) {
  DifFrameAssembler assembler;
  const auto frames = Feed(Packetize(*ntsc_, DvSystem::k525_60), &assembler);
  ASSERT_EQ(frames.size(), 3u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].system, DvSystem::k525_60);
    EXPECT_FALSE(frames[i].damaged) << frames[i].damage;
    EXPECT_EQ(frames[i].data, (*ntsc_)[i]);
  }
  const std::string path = WriteDv(frames, "swimcap-dif-ntsc");
  EXPECT_EQ(Probe(path), "720,480,3");
  std::filesystem::remove(path);
}

TEST_F(DvFrames, LostPacketMarksOnlyThatFrameDamaged) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  // Frame 2 loses its packet 102 (blocks 612..617: video blocks 5..10 of DIF sequence 4).
  std::erase_if(packets, [](const Packet& p) { return p.frame == 2 && p.index == 102; });
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 6u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i == 2) continue;
    EXPECT_FALSE(frames[i].damaged) << i << ": " << frames[i].damage;
    EXPECT_EQ(frames[i].data, (*pal_)[i]);
  }
  EXPECT_TRUE(frames[2].damaged);
  EXPECT_EQ(frames[2].blocks_missing, 6u);
  EXPECT_NE(frames[2].damage.find("6 of 1800 DIF blocks missing (first: video block 5 of DIF sequence 4)"),
            std::string::npos)
      << frames[2].damage;
  // Still a structurally valid, full-size frame (missing blocks are concealment filler).
  EXPECT_EQ(frames[2].data.size(), 144000u);
  EXPECT_EQ(CheckDvFrame(frames[2].data), "");
  EXPECT_EQ(assembler.stats().frames_damaged, 1u);
  const std::string path = WriteDv(frames, "swimcap-dif-lost");
  EXPECT_EQ(Probe(path), "720,576,6");
  std::filesystem::remove(path);
}

TEST_F(DvFrames, LostHeaderOfALaterSequenceIsFilledWithTheFramesOwnSystem) {
  // Found by fuzz_dif_frame_assembler: an NTSC frame missing the header of DIF sequence 1
  // got a filler header of 0xFF bytes, whose DSF bit says 625/50.
  auto packets = Packetize(*ntsc_, DvSystem::k525_60);
  // Packet 25 carries blocks 150..155: the header, subcodes and VAUX of DIF sequence 1.
  std::erase_if(packets, [](const Packet& p) { return p.frame == 1 && p.index == 25; });
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_TRUE(frames[1].damaged);
  EXPECT_EQ(frames[1].blocks_missing, 6u);
  EXPECT_NE(frames[1].damage.find("first: header block 0 of DIF sequence 1"), std::string::npos)
      << frames[1].damage;
  EXPECT_EQ(CheckDvFrame(frames[1].data), "");
  const std::string path = WriteDv(frames, "swimcap-dif-ntsc-header");
  EXPECT_EQ(Probe(path), "720,480,3");
  std::filesystem::remove(path);
}

TEST_F(DvFrames, BusReportedDropIsAReason) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  DifFrameAssembler assembler;
  std::vector<AssembledDvFrame> frames;
  for (const auto& p : packets) {
    if (p.frame == 1 && p.index == 50) continue;  // lost ...
    const unsigned dropped = (p.frame == 1 && p.index == 51) ? 1 : 0;  // ... and reported
    assembler.Push(p.payload, dropped, p.arrival, &frames);
  }
  assembler.Flush(&frames);
  ASSERT_EQ(frames.size(), 6u);
  EXPECT_TRUE(frames[1].damaged);
  EXPECT_NE(frames[1].damage.find("bus reported 1 packet(s) lost"), std::string::npos) << frames[1].damage;
  EXPECT_EQ(assembler.stats().packets_lost_reported, 1u);
}

TEST_F(DvFrames, CorruptBlockIdIsDamageNotAcceptance) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  for (auto& p : packets) {
    if (p.frame == 3 && p.index == 200) p.payload[80 * 2] = 0xE0;  // section type 7
    if (p.frame == 4 && p.index == 10) p.payload[1] = 0xF7;       // DIF sequence 15
  }
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 6u);
  EXPECT_TRUE(frames[3].damaged);
  EXPECT_NE(frames[3].damage.find("section type 7"), std::string::npos) << frames[3].damage;
  EXPECT_TRUE(frames[4].damaged);
  EXPECT_NE(frames[4].damage.find("DIF sequence 15 does not exist"), std::string::npos) << frames[4].damage;
  EXPECT_FALSE(frames[5].damaged);
  EXPECT_EQ(frames[5].data, (*pal_)[5]);
}

TEST_F(DvFrames, DuplicatePacketIsDamage) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  auto it = std::find_if(packets.begin(), packets.end(),
                         [](const Packet& p) { return p.frame == 1 && p.index == 7; });
  ASSERT_NE(it, packets.end());
  packets.insert(it + 1, *it);
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 6u);
  EXPECT_TRUE(frames[1].damaged);
  EXPECT_NE(frames[1].damage.find("duplicate"), std::string::npos) << frames[1].damage;
  EXPECT_EQ(frames[1].data, (*pal_)[1]) << "the first copy of each block is kept";
}

TEST_F(DvFrames, LostHeaderResyncsAtNextFrameAndCountsTheLoss) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  // Frame 2's first packet (its header) never arrives: the rest of frame 2 cannot be
  // placed; the assembler waits for frame 3's header and says one frame was lost.
  std::erase_if(packets, [](const Packet& p) { return p.frame == 2 && p.index == 0; });
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_EQ(frames[2].data, (*pal_)[3]);
  EXPECT_FALSE(frames[2].damaged) << frames[2].damage;
  EXPECT_EQ(frames[2].frames_lost_before, 1u);
  EXPECT_EQ(frames[1].frames_lost_before, 0u);
  EXPECT_EQ(assembler.stats().frames_lost, 1u);
  EXPECT_EQ(assembler.stats().blocks_discarded, 1794u);
}

TEST_F(DvFrames, TruncatedFrameThenWholeFramesLostByTime) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  // The bus goes away in the middle of frame 1 and comes back at frame 4's header.
  std::erase_if(packets, [](const Packet& p) {
    return (p.frame == 1 && p.index >= 150) || p.frame == 2 || p.frame == 3;
  });
  DifFrameAssembler assembler;
  const auto frames = Feed(packets, &assembler);
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_TRUE(frames[1].damaged);
  EXPECT_EQ(frames[1].blocks_missing, 900u);
  EXPECT_EQ(frames[2].data, (*pal_)[4]);
  EXPECT_EQ(frames[2].frames_lost_before, 2u) << "frames 2 and 3 never arrived";
}

TEST_F(DvFrames, GarbageBeforeTheFirstHeaderIsSkipped) {
  auto packets = Packetize(*pal_, DvSystem::k625_50);
  std::erase_if(packets, [](const Packet& p) { return p.frame == 0 && p.index < 3; });
  std::vector<Packet> with_noise;
  with_noise.push_back(Packet{std::vector<std::uint8_t>(480, 0xE5), MonotonicTime::FromNs(1), 0, 0});
  with_noise.push_back(Packet{std::vector<std::uint8_t>(100, 0x00), MonotonicTime::FromNs(2), 0, 0});
  with_noise.insert(with_noise.end(), packets.begin(), packets.end());
  DifFrameAssembler assembler;
  const auto frames = Feed(with_noise, &assembler);
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_EQ(frames[0].data, (*pal_)[1]);
  EXPECT_FALSE(frames[0].damaged);
  EXPECT_EQ(frames[0].frames_lost_before, 1u) << "the headless rest of frame 0";
  EXPECT_GT(assembler.stats().blocks_discarded, 0u);
}

}  // namespace
}  // namespace swimcap::capture::dv1394

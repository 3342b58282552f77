#include "capture/backends/aravis/aravis_support.h"

#include <gtest/gtest.h>

namespace swimcap::capture::aravis {
namespace {

TEST(AravisOptions, DefaultsAndParsing) {
  auto parsed = ParseAravisOptions({});
  ASSERT_TRUE(parsed.ok());
  EXPECT_EQ(parsed->packet_size, 0);
  EXPECT_EQ(parsed->socket_buffer_bytes, 4 << 20);
  EXPECT_TRUE(parsed->packet_resend);

  parsed = ParseAravisOptions({{"packet_size", "1400"},
                               {"packet_socket", "off"},
                               {"socket_buffer_bytes", "8388608"},
                               {"packet_resend", "off"},
                               {"buffers", "8"},
                               {"exposure_us", "2500.5"}});
  ASSERT_TRUE(parsed.ok()) << parsed.error().ToString();
  EXPECT_EQ(parsed->packet_size, 1400);
  EXPECT_EQ(parsed->packet_socket, AravisOptions::PacketSocket::kOff);
  EXPECT_EQ(parsed->socket_buffer_bytes, 8388608);
  EXPECT_FALSE(parsed->packet_resend);
  EXPECT_EQ(parsed->buffers, 8);
  EXPECT_DOUBLE_EQ(*parsed->exposure_us, 2500.5);
}

TEST(AravisOptions, BadValuesNameTheKey) {
  auto r = ParseAravisOptions({{"packet_size", "14x"}});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("packet_size"), std::string::npos);
  r = ParseAravisOptions({{"packet_sise", "1400"}});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("unknown option 'packet_sise'"), std::string::npos);
  r = ParseAravisOptions({{"buffers", "1"}});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("buffers"), std::string::npos);
  r = ParseAravisOptions({{"packet_resend", "maybe"}});
  ASSERT_FALSE(r.ok());
  r = ParseAravisOptions({{"exposure_us", "-3"}});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
}

TEST(AravisPixelFormat, RoundTrip) {
  for (PixelFormat f : {PixelFormat::kMono8, PixelFormat::kRgb24, PixelFormat::kBgr24,
                        PixelFormat::kYuyv422, PixelFormat::kUyvy422}) {
    auto arv = ToArvPixelFormat(f);
    ASSERT_TRUE(arv.ok());
    auto back = FromArvPixelFormat(*arv);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, f);
  }
  EXPECT_EQ(*ToArvPixelFormat(PixelFormat::kMono8), ARV_PIXEL_FORMAT_MONO_8);
  EXPECT_FALSE(ToArvPixelFormat(PixelFormat::kDv).ok());
  EXPECT_FALSE(FromArvPixelFormat(ARV_PIXEL_FORMAT_MONO_16).ok());
}

TEST(BufferStatus, Classification) {
  EXPECT_EQ(ClassifyBufferStatus(ARV_BUFFER_STATUS_SUCCESS), BufferDisposition::kComplete);
  for (auto s : {ARV_BUFFER_STATUS_MISSING_PACKETS, ARV_BUFFER_STATUS_TIMEOUT,
                 ARV_BUFFER_STATUS_SIZE_MISMATCH, ARV_BUFFER_STATUS_WRONG_PACKET_ID,
                 ARV_BUFFER_STATUS_CLEARED, ARV_BUFFER_STATUS_UNKNOWN}) {
    EXPECT_EQ(ClassifyBufferStatus(s), BufferDisposition::kDamaged) << BufferStatusName(s);
  }
  EXPECT_EQ(ClassifyBufferStatus(ARV_BUFFER_STATUS_ABORTED), BufferDisposition::kDiscard);
  EXPECT_STREQ(BufferStatusName(ARV_BUFFER_STATUS_MISSING_PACKETS), "missing-packets");
}

TEST(BufferAccounting, GapsDamageAndTimes) {
  BufferAccounting acc(false);
  backends::ClockPair now{5000000000, 1700000000000000000, 100};
  // Frame 1 complete, system stamp 1 ms before "now" on the realtime clock.
  auto o = acc.Account(ARV_BUFFER_STATUS_SUCCESS, 1, 123456789, 1700000000000000000 - 1000000, now);
  EXPECT_EQ(o.disposition, BufferDisposition::kComplete);
  EXPECT_EQ(o.metadata.sequence, 0u);
  EXPECT_EQ(o.metadata.flags, 0u);
  EXPECT_EQ(o.metadata.device_time.ns(), 123456789);
  EXPECT_EQ(o.metadata.host_time.ns(), 5000000000 - 1000000);
  // Frame 2 has missing packets: delivered, flagged damaged.
  o = acc.Account(ARV_BUFFER_STATUS_MISSING_PACKETS, 2, 0, 0, now);
  EXPECT_EQ(o.disposition, BufferDisposition::kDamaged);
  EXPECT_TRUE(o.metadata.flags & kFrameDamaged);
  EXPECT_FALSE(o.metadata.device_time.valid());            // no device stamp
  EXPECT_EQ(o.metadata.host_time.ns(), now.monotonic_ns);  // no system stamp: now
  // Frames 3, 4 never arrived.
  o = acc.Account(ARV_BUFFER_STATUS_SUCCESS, 5, 1, 1, now);
  EXPECT_EQ(o.metadata.sequence, 4u);
  EXPECT_EQ(o.metadata.dropped_before, 2u);
  EXPECT_TRUE(o.metadata.flags & kFrameDroppedBefore);
  // Aborted at stop: not a frame, but counted.
  o = acc.Account(ARV_BUFFER_STATUS_ABORTED, 6, 1, 1, now);
  EXPECT_EQ(o.disposition, BufferDisposition::kDiscard);
  EXPECT_EQ(acc.delivered(), 3u);
  EXPECT_EQ(acc.damaged(), 1u);
  EXPECT_EQ(acc.dropped(), 2u);
  EXPECT_EQ(acc.discarded(), 1u);
  EXPECT_EQ(acc.count(ARV_BUFFER_STATUS_SUCCESS), 2u);
  EXPECT_EQ(acc.count(ARV_BUFFER_STATUS_MISSING_PACKETS), 1u);
  EXPECT_EQ(acc.Summary(), "success=2 missing-packets=1 aborted=1 frame-id-gaps=2");
}

TEST(BufferAccounting, SixteenBitIdWrap) {
  BufferAccounting acc(false);
  backends::ClockPair now{1, 1, 0};
  acc.Account(ARV_BUFFER_STATUS_SUCCESS, 65535, 0, 0, now);
  auto o = acc.Account(ARV_BUFFER_STATUS_SUCCESS, 1, 0, 0, now);
  EXPECT_EQ(o.metadata.dropped_before, 0u);
  EXPECT_EQ(o.metadata.sequence, 1u);
}

TEST(BufferAccounting, StaleIdIsFlaggedAndDoesNotShiftTheCount) {
  // Seen with arv-fake-gv-camera -r: an id from the past arrives between good ones.
  BufferAccounting acc(false);
  backends::ClockPair now{1, 1, 0};
  acc.Account(ARV_BUFFER_STATUS_SUCCESS, 65420, 0, 0, now);
  acc.Account(ARV_BUFFER_STATUS_MISSING_PACKETS, 65421, 0, 0, now);
  auto o = acc.Account(ARV_BUFFER_STATUS_MISSING_PACKETS, 65407, 0, 0, now);
  EXPECT_TRUE(o.discontinuity);
  EXPECT_EQ(o.disposition, BufferDisposition::kDamaged);
  EXPECT_EQ(o.metadata.sequence, 1u);
  EXPECT_TRUE(o.metadata.flags & kFrameDuplicate);
  EXPECT_TRUE(o.metadata.flags & kFrameDamaged);
  o = acc.Account(ARV_BUFFER_STATUS_SUCCESS, 65423, 0, 0, now);
  EXPECT_FALSE(o.discontinuity);
  EXPECT_EQ(o.metadata.sequence, 3u);
  EXPECT_EQ(o.metadata.dropped_before, 1u);
  EXPECT_EQ(acc.damaged(), 2u);
  EXPECT_EQ(acc.delivered(), 4u);
}

TEST(BufferAccounting, LeaderlessBufferIsOneDeviceDropNotADuplicate) {
  // chaos camera-loss (-r 5, 16 buffers): frame 65430's leader was lost; its buffer came
  // back with the id and times of the frame it held 16 frames before (65414), which used
  // to be filed as a damaged duplicate of 65429 *and* counted in the gap before 65431:
  // two lines for one sequence, none right. The grab loop zeroes a buffer's id before
  // re-queueing it, so a leaderless frame comes back with id 0: discarded, and counted
  // once, as the gap the next frame shows.
  BufferAccounting acc(false);
  backends::ClockPair now{1, 1, 0};
  acc.Account(ARV_BUFFER_STATUS_SUCCESS, 65428, 0, 0, now);
  acc.Account(ARV_BUFFER_STATUS_SUCCESS, 65429, 0, 0, now);
  auto o = acc.Account(ARV_BUFFER_STATUS_TIMEOUT, 0, 0, 0, now);
  EXPECT_EQ(o.disposition, BufferDisposition::kDiscard);
  EXPECT_FALSE(o.discontinuity);
  o = acc.Account(ARV_BUFFER_STATUS_MISSING_PACKETS, 65431, 0, 0, now);
  EXPECT_EQ(o.disposition, BufferDisposition::kDamaged);
  EXPECT_FALSE(o.discontinuity);
  EXPECT_EQ(o.metadata.sequence, 3u);
  EXPECT_EQ(o.metadata.dropped_before, 1u);
  EXPECT_EQ(acc.no_leader(), 1u);
  EXPECT_EQ(acc.discarded(), 1u);
  EXPECT_EQ(acc.delivered(), 3u);
  EXPECT_EQ(acc.dropped(), 1u);
  EXPECT_EQ(acc.Summary(), "success=2 timeout=1 missing-packets=1 no-leader=1 frame-id-gaps=1");
  // A fresh buffer (never filled) whose first frame loses its leader: the same.
  BufferAccounting first(false);
  EXPECT_EQ(first.Account(ARV_BUFFER_STATUS_MISSING_PACKETS, 0, 0, 0, now).disposition,
            BufferDisposition::kDiscard);
  o = first.Account(ARV_BUFFER_STATUS_SUCCESS, 7, 0, 0, now);
  EXPECT_EQ(o.metadata.sequence, 0u);
  EXPECT_EQ(first.no_leader(), 1u);
  // Not GigE (USB3 Vision block ids start at 0): id 0 is a frame.
  BufferAccounting u3v(false, /*gige=*/false);
  EXPECT_NE(u3v.Account(ARV_BUFFER_STATUS_SUCCESS, 0, 0, 0, now).disposition, BufferDisposition::kDiscard);
  EXPECT_EQ(u3v.no_leader(), 0u);
}

TEST(SocketBuffer, JudgeWarnsWithTheSysctl) {
  auto ok = JudgeSocketBuffer(4 << 20, 8 << 20, 4 << 20);
  EXPECT_EQ(ok.granted, 4 << 20);
  EXPECT_FALSE(ok.warning);
  auto capped = JudgeSocketBuffer(16 << 20, 425984, 212992);
  EXPECT_EQ(capped.granted, 212992);
  ASSERT_TRUE(capped.warning);
  EXPECT_NE(capped.warning->find("sysctl -w net.core.rmem_max=16777216"), std::string::npos);
  EXPECT_NE(capped.warning->find("212992"), std::string::npos);
}

TEST(SocketBuffer, ProbeMatchesTheKernelLimit) {
  // Ask for more than any sane rmem_max: the kernel caps it, and the probe says so.
  auto probe = ProbeSocketBuffer(1 << 30);
  ASSERT_TRUE(probe.ok()) << probe.error().ToString();
  if (probe->rmem_max > 0) {
    EXPECT_EQ(probe->granted, probe->rmem_max);
  }
  EXPECT_TRUE(probe->warning.has_value());
  auto small = ProbeSocketBuffer(65536);
  ASSERT_TRUE(small.ok());
  EXPECT_EQ(small->granted, 65536);
  EXPECT_FALSE(small->warning);
}

}  // namespace
}  // namespace swimcap::capture::aravis

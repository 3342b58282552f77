#include "capture/backends/v4l2/v4l2_support.h"

#include <gtest/gtest.h>

namespace swimcap::capture::v4l2 {
namespace {

TEST(V4l2Fourcc, MappingBothWays) {
  EXPECT_EQ(FourccToString(V4L2_PIX_FMT_YUYV), "YUYV");
  EXPECT_EQ(FourccToString(V4L2_PIX_FMT_MJPEG), "MJPG");
  EXPECT_EQ(FourccToString(0x01020304), "????");
  EXPECT_EQ(*FromV4l2Fourcc(V4L2_PIX_FMT_UYVY), PixelFormat::kUyvy422);
  EXPECT_EQ(*FromV4l2Fourcc(V4L2_PIX_FMT_JPEG), PixelFormat::kMjpeg);
  EXPECT_EQ(*FromV4l2Fourcc(V4L2_PIX_FMT_GREY), PixelFormat::kMono8);
  EXPECT_EQ(*ToV4l2Fourcc(PixelFormat::kMjpeg), V4L2_PIX_FMT_MJPEG);
  EXPECT_EQ(*ToV4l2Fourcc(PixelFormat::kYuv420p), V4L2_PIX_FMT_YUV420);
  auto bad = FromV4l2Fourcc(V4L2_PIX_FMT_NV12);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("NV12"), std::string::npos);
}

TEST(V4l2Field, OrderFromLayoutAndStandard) {
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_NONE, 0), FieldOrder::kProgressive);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED_TB, 0), FieldOrder::kTopFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED_BT, 0), FieldOrder::kBottomFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_SEQ_TB, 0), FieldOrder::kTopFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_SEQ_BT, 0), FieldOrder::kBottomFirst);
  // INTERLACED follows the standard: NTSC bottom first, PAL/SECAM top first.
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED, V4L2_STD_NTSC_M), FieldOrder::kBottomFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED, V4L2_STD_PAL_B), FieldOrder::kTopFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_ALTERNATE, V4L2_STD_SECAM), FieldOrder::kTopFirst);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED, 0), FieldOrder::kUnknown);
  EXPECT_EQ(FieldOrderFromV4l2(V4L2_FIELD_INTERLACED, V4L2_STD_ALL), FieldOrder::kUnknown);
  EXPECT_EQ(FieldLayoutFromV4l2(V4L2_FIELD_SEQ_BT), FieldLayout::kSequential);
  EXPECT_EQ(FieldLayoutFromV4l2(V4L2_FIELD_ALTERNATE), FieldLayout::kAlternate);
  EXPECT_EQ(FieldLayoutFromV4l2(V4L2_FIELD_INTERLACED_BT), FieldLayout::kInterleaved);
  EXPECT_STREQ(V4l2FieldName(V4L2_FIELD_SEQ_TB), "seq-tb");
}

std::vector<Candidate> Webcam() {
  return {
      {V4L2_PIX_FMT_YUYV, 640, 480, 1, 30},  {V4L2_PIX_FMT_YUYV, 640, 480, 1, 15},
      {V4L2_PIX_FMT_YUYV, 1280, 720, 1, 10}, {V4L2_PIX_FMT_MJPEG, 1280, 720, 1, 30},
      {V4L2_PIX_FMT_MJPEG, 1920, 1080, 1, 30}, {V4L2_PIX_FMT_MJPEG, 1920, 1080, 1, 60},
  };
}

TEST(V4l2Select, ExactSizeNearestRate) {
  Format f;
  f.pixel_format = PixelFormat::kYuyv422;
  f.width = 640;
  f.height = 480;
  f.rate_num = 25;
  f.rate_den = 1;
  auto c = SelectCandidate(Webcam(), f);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->interval_den, 30u);  // 1/30 is nearer 1/25 than 1/15
  f.rate_num = 12;
  EXPECT_EQ(SelectCandidate(Webcam(), f)->interval_den, 15u);
}

TEST(V4l2Select, LargestWhenNoSizeAskedAndMjpegPassthrough) {
  Format f;
  f.pixel_format = PixelFormat::kMjpeg;
  f.width = 0;
  f.height = 0;
  f.rate_num = 60;
  auto c = SelectCandidate(Webcam(), f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->width, 1920);
  EXPECT_EQ(c->interval_den, 60u);
}

TEST(V4l2Select, ErrorsListWhatIsOffered) {
  Format f;
  f.pixel_format = PixelFormat::kMono8;
  f.width = 640;
  f.height = 480;
  auto c = SelectCandidate(Webcam(), f);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("offers: YUYV, MJPG"), std::string::npos) << c.error().message;
  f.pixel_format = PixelFormat::kYuyv422;
  f.width = 720;
  f.height = 576;
  c = SelectCandidate(Webcam(), f);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("sizes: 640x480, 1280x720"), std::string::npos) << c.error().message;
  EXPECT_EQ(c.error().code, ErrorCode::kUnsupported);
}

TEST(V4l2Fields, SequentialToInterleavedAndWeave) {
  // 4 lines of 2 bytes; SEQ_TB stores top lines (0, 2) then bottom lines (1, 3).
  const std::vector<std::uint8_t> seq = {0, 0, 2, 2, 1, 1, 3, 3};
  std::vector<std::uint8_t> out(8);
  InterleaveSequentialFields(seq, 2, 4, /*first_is_top=*/true, out);
  EXPECT_EQ(out, (std::vector<std::uint8_t>{0, 0, 1, 1, 2, 2, 3, 3}));
  // SEQ_BT stores the bottom field first.
  const std::vector<std::uint8_t> seq_bt = {1, 1, 3, 3, 0, 0, 2, 2};
  InterleaveSequentialFields(seq_bt, 2, 4, /*first_is_top=*/false, out);
  EXPECT_EQ(out, (std::vector<std::uint8_t>{0, 0, 1, 1, 2, 2, 3, 3}));
  const std::vector<std::uint8_t> top = {0, 2}, bottom = {1, 3};
  std::vector<std::uint8_t> woven(4);
  WeaveFields(top, bottom, 1, 2, woven);
  EXPECT_EQ(woven, (std::vector<std::uint8_t>{0, 1, 2, 3}));
}

FieldPairer::Field MakeField(std::uint32_t which, std::uint32_t sequence, std::uint8_t value,
                             std::int64_t t_ns, std::uint32_t flags = 0) {
  FieldPairer::Field f;
  f.field = which;
  f.sequence = sequence;
  f.flags = flags;
  f.bytesused = 4;  // 2 lines of 2 bytes
  f.time.host_time = MonotonicTime::FromNs(t_ns);
  f.data.assign(4, value);
  return f;
}

TEST(V4l2Fields, AlternatePairsShareASequence) {
  // PAL order (top first). Fields of frame n both carry sequence n.
  FieldPairer pairer(2, 2, /*top_first=*/true);
  std::vector<FieldPairer::Woven> out;
  pairer.Push(MakeField(V4L2_FIELD_TOP, 7, 0xA, 100), &out);
  EXPECT_TRUE(out.empty()) << "the first field waits for its partner";
  pairer.Push(MakeField(V4L2_FIELD_BOTTOM, 7, 0xB, 120), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete);
  EXPECT_FALSE(out[0].second_damaged);
  EXPECT_EQ(out[0].first.sequence, 7u);
  EXPECT_EQ(out[0].first.time.host_time.ns(), 100);  // timed by its first field
  EXPECT_EQ(out[0].data, (std::vector<std::uint8_t>{0xA, 0xA, 0xB, 0xB, 0xA, 0xA, 0xB, 0xB}));
}

TEST(V4l2Fields, AlternateLostFieldsGiveIncompleteFrames) {
  FieldPairer pairer(2, 2, /*top_first=*/false);  // NTSC: bottom first
  std::vector<FieldPairer::Woven> out;
  pairer.Push(MakeField(V4L2_FIELD_BOTTOM, 1, 0xB, 0), &out);
  pairer.Push(MakeField(V4L2_FIELD_BOTTOM, 2, 0xC, 33), &out);  // frame 1's top field lost
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].complete);
  EXPECT_EQ(out[0].first.sequence, 1u);
  // Bottom lines carry the field, top lines are blank.
  EXPECT_EQ(out[0].data, (std::vector<std::uint8_t>{0, 0, 0xB, 0xB, 0, 0, 0xB, 0xB}));
  out.clear();
  pairer.Push(MakeField(V4L2_FIELD_TOP, 3, 0xD, 70), &out);  // frame 2's top lost, 3's bottom lost
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].first.sequence, 2u);
  EXPECT_FALSE(out[0].complete);
  EXPECT_EQ(out[1].first.sequence, 3u);
  EXPECT_FALSE(out[1].complete);
  EXPECT_EQ(out[1].data, (std::vector<std::uint8_t>{0xD, 0xD, 0, 0, 0xD, 0xD, 0, 0}));
  out.clear();
  pairer.Push(MakeField(V4L2_FIELD_BOTTOM, 4, 0xE, 100), &out);
  pairer.Push(MakeField(V4L2_FIELD_TOP, 4, 0xF, 117, V4L2_BUF_FLAG_ERROR), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete);
  EXPECT_TRUE(out[0].second_damaged);
  pairer.Push(MakeField(V4L2_FIELD_BOTTOM, 5, 0x1, 133), &out);
  pairer.Flush(&out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[1].complete);
}

TEST(V4l2Time, TimestampSources) {
  const backends::ClockPair now{50000000000, 1700000000000000000, 10};
  // Monotonic kernel stamp: used as is.
  auto t = ResolveBufferTime(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE, 49, 990000, now);
  EXPECT_TRUE(t.from_kernel);
  EXPECT_TRUE(t.start_of_exposure);
  EXPECT_EQ(t.host_time.ns(), 49990000000);
  // Unknown clock (old drivers: gettimeofday): converted from realtime.
  t = ResolveBufferTime(V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN, 1700000000, 0, now);
  EXPECT_TRUE(t.from_kernel);
  EXPECT_FALSE(t.start_of_exposure);
  EXPECT_EQ(t.host_time.ns(), 50000000000);
  // Copied stamps and zero stamps are not capture times.
  t = ResolveBufferTime(V4L2_BUF_FLAG_TIMESTAMP_COPY, 12, 0, now);
  EXPECT_FALSE(t.from_kernel);
  EXPECT_EQ(t.host_time.ns(), now.monotonic_ns);
  t = ResolveBufferTime(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 0, 0, now);
  EXPECT_FALSE(t.from_kernel);
}

TEST(V4l2Accounting, GapsWrapErrorsAndShortBuffers) {
  BufferAccounting acc;
  BufferTime t{MonotonicTime::FromNs(5), true, false};
  auto o = acc.Account(0xFFFFFFFEu, 0, 100, 100, t, FieldOrder::kTopFirst);
  EXPECT_EQ(o.metadata.sequence, 0u);
  EXPECT_TRUE(o.metadata.flags & kFrameHostTimeKernel);
  EXPECT_EQ(o.metadata.field_order, FieldOrder::kTopFirst);
  o = acc.Account(1, 0, 100, 100, t, FieldOrder::kTopFirst);  // 0xFFFFFFFF and 0 lost
  EXPECT_EQ(o.metadata.sequence, 3u);
  EXPECT_EQ(o.metadata.dropped_before, 2u);
  EXPECT_FALSE(o.damaged);
  o = acc.Account(2, V4L2_BUF_FLAG_ERROR, 100, 100, t, FieldOrder::kTopFirst);
  EXPECT_TRUE(o.damaged);
  EXPECT_TRUE(o.metadata.flags & kFrameDamaged);
  o = acc.Account(3, 0, 60, 100, t, FieldOrder::kTopFirst);
  EXPECT_TRUE(o.damaged);
  EXPECT_NE(o.damage.find("60 of 100"), std::string::npos);
  o = acc.Account(4, 0, 7000, 0, t, FieldOrder::kProgressive);  // MJPEG: any size but 0
  EXPECT_FALSE(o.damaged);
  o = acc.Account(5, 0, 0, 0, t, FieldOrder::kProgressive);
  EXPECT_TRUE(o.damaged);
  o = acc.Account(5, 0, 10, 0, t, FieldOrder::kProgressive);
  EXPECT_TRUE(o.metadata.flags & kFrameDuplicate);
  EXPECT_EQ(acc.delivered(), 7u);
  EXPECT_EQ(acc.damaged(), 3u);
  EXPECT_EQ(acc.dropped(), 2u);
}

TEST(V4l2Options, ParseAndReject) {
  auto o = ParseV4l2Options({{"buffers", "6"}, {"input", "1"}, {"standard", "pal"}});
  ASSERT_TRUE(o.ok()) << o.error().ToString();
  EXPECT_EQ(o->buffers, 6);
  EXPECT_EQ(*o->input, 1);
  EXPECT_EQ(*o->standard, V4L2_STD_PAL);
  EXPECT_FALSE(ParseV4l2Options({{"buffers", "1"}}).ok());
  auto bad = ParseV4l2Options({{"standard", "pal-m"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("standard"), std::string::npos);
  bad = ParseV4l2Options({{"fps", "25"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("unknown option 'fps'"), std::string::npos);
}

}  // namespace
}  // namespace swimcap::capture::v4l2

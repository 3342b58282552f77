#include <gtest/gtest.h>

#include "capture/recording/sidecar/frames_csv.h"
#include "capture/recording/sidecar/manifest.h"
#include "common/time.h"

namespace swimcap::capture::recording {
namespace {

std::string Csv(const std::string& body) { return std::string(FramesCsvHeader()) + "\n" + body; }

TEST(FramesCsv, RoundTripsEveryStatusAndUnknownTimes) {
  std::vector<FrameRecord> records = {
      {0, FrameStatus::kWritten, 1, 0, 7, 100, 2000, 3000, 50, 0},
      {-1, FrameStatus::kDroppedDevice, 3, 0, 8, kInvalidTimeNs, kInvalidTimeNs, kInvalidTimeNs,
       kInvalidTimeNs, 0},
      {1, FrameStatus::kDamaged, 1, 1, 11, kInvalidTimeNs, -5, -5, 0, 3},
      {-1, FrameStatus::kDroppedQueueFull, 1, 1, 12, 1, 2, 3, 4, 0},
  };
  std::string text = std::string(FramesCsvHeader()) + "\n";
  for (const auto& r : records) text += FormatFrameRecord(r);
  auto parsed = ParseFramesCsv(text, "cam.frames.csv");
  ASSERT_TRUE(parsed.ok()) << parsed.error().ToString();
  EXPECT_EQ(parsed->records, records);
  EXPECT_FALSE(parsed->truncated_tail);
}

TEST(FramesCsv, PartialLastLineIsReportedNotParsed) {
  auto parsed = ParseFramesCsv(Csv("0,written,1,0,0,,1,1,0,0\n1,writ"), "x.csv");
  ASSERT_TRUE(parsed.ok()) << parsed.error().ToString();
  EXPECT_EQ(parsed->records.size(), 1u);
  EXPECT_TRUE(parsed->truncated_tail);
}

TEST(FramesCsv, ErrorsNameFileLineAndColumn) {
  auto bad_status = ParseFramesCsv(Csv("0,written,1,0,0,,1,1,0,0\n1,lost,1,0,1,,2,2,0,0\n"), "a.csv");
  ASSERT_FALSE(bad_status.ok());
  EXPECT_NE(bad_status.error().message.find("a.csv:3:3: column 'status'"), std::string::npos)
      << bad_status.error().message;

  auto bad_time = ParseFramesCsv(Csv("0,written,1,0,0,,12x,1,0,0\n"), "b.csv");
  ASSERT_FALSE(bad_time.ok());
  EXPECT_NE(bad_time.error().message.find("b.csv:2:18: column 'host_ns'"), std::string::npos)
      << bad_time.error().message;

  auto few = ParseFramesCsv(Csv("0,written,1\n"), "c.csv");
  ASSERT_FALSE(few.ok());
  EXPECT_NE(few.error().message.find("c.csv:2:"), std::string::npos);
  EXPECT_NE(few.error().message.find("expected 10 fields, got 3"), std::string::npos);

  auto header = ParseFramesCsv("index,status\n", "d.csv");
  ASSERT_FALSE(header.ok());
  EXPECT_NE(header.error().message.find("d.csv:1:1: expected header"), std::string::npos);

  EXPECT_FALSE(ParseFramesCsv("", "e.csv").ok());
}

TEST(FramesCsv, RejectsInconsistentLines) {
  // Index gap.
  EXPECT_FALSE(ParseFramesCsv(Csv("0,written,1,0,0,,1,1,0,0\n2,written,1,0,1,,2,2,0,0\n"), "f").ok());
  // A dropped frame with an index.
  EXPECT_FALSE(ParseFramesCsv(Csv("0,dropped-queue-full,1,0,0,,1,1,0,0\n"), "f").ok());
  // A written frame standing for several.
  EXPECT_FALSE(ParseFramesCsv(Csv("0,written,2,0,0,,1,1,0,0\n"), "f").ok());
  // Too many fields, empty line, negative sequence.
  EXPECT_FALSE(ParseFramesCsv(Csv("0,written,1,0,0,,1,1,0,0,9\n"), "f").ok());
  EXPECT_FALSE(ParseFramesCsv(Csv("\n"), "f").ok());
  EXPECT_FALSE(ParseFramesCsv(Csv("0,written,1,0,-1,,1,1,0,0\n"), "f").ok());
}

Manifest SampleManifest() {
  Manifest m;
  m.take = "t1";
  m.node = "n1";
  m.state = "stopped";
  m.software_version = "0.1.0";
  m.created_utc = "2026-12-14T20:00:00.000Z";
  m.start_session_ns = 1000;
  m.stop_session_ns = kInvalidTimeNs;
  m.clock = {"identity", "host-monotonic", 0, 0, ""};
  ManifestCamera c;
  c.name = "cam0";
  c.backend = "testpattern";
  c.device_id = "0";
  c.format = {"yuv420p", 720, 576, 25, 1, "bottom-first"};
  c.container = "matroska";
  c.codec = "ffv1";
  c.files = {"cam0.mkv"};
  c.frames_csv = "cam0.frames.csv";
  c.frames_written = 10;
  c.drops = {1, 2, 3};
  c.first_session_ns = 5;
  c.last_session_ns = kInvalidTimeNs;
  c.status = "ok";
  m.cameras.push_back(c);
  return m;
}

TEST(Manifest, RoundTrips) {
  const Manifest m = SampleManifest();
  auto parsed = ParseManifest(ManifestToJson(m), "manifest.json");
  ASSERT_TRUE(parsed.ok()) << parsed.error().ToString();
  EXPECT_EQ(*parsed, m);
  ASSERT_NE(parsed->Find("cam0"), nullptr);
  EXPECT_EQ(parsed->Find("nope"), nullptr);
}

TEST(Manifest, ErrorsNameTheField) {
  std::string text = ManifestToJson(SampleManifest());
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    t.replace(t.find(from), from.size(), to);
    return ParseManifest(t, "m.json");
  };
  auto bad_width = replace("\"width\": 720", "\"width\": \"720\"");
  ASSERT_FALSE(bad_width.ok());
  EXPECT_NE(bad_width.error().message.find("m.json: $.cameras[0].format.width: expected an integer"),
            std::string::npos)
      << bad_width.error().message;
  auto unknown = replace("\"take\"", "\"tkae\"");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message.find("$.tkae: unknown key"), std::string::npos) << unknown.error().message;
  auto escape = replace("\"cam0.mkv\"", "\"../x.mkv\"");
  ASSERT_FALSE(escape.ok());
  EXPECT_NE(escape.error().message.find("$.cameras[0].files[0]"), std::string::npos);
  auto negative = replace("\"queue_full\": 2", "\"queue_full\": -2");
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(negative.error().message.find("queue_full: must not be negative"), std::string::npos);
  auto syntax = ParseManifest("{\n  \"format\": ,\n}", "s.json");
  ASSERT_FALSE(syntax.ok());
  EXPECT_NE(syntax.error().message.find("s.json:2:"), std::string::npos) << syntax.error().message;
  EXPECT_FALSE(ParseManifest("[]", "a.json").ok());
  auto extra = replace("\"node\"", "\"nodes\": 1, \"node\"");
  ASSERT_FALSE(extra.ok());
  EXPECT_NE(extra.error().message.find("$.nodes: unknown key"), std::string::npos) << extra.error().message;
}

}  // namespace
}  // namespace swimcap::capture::recording

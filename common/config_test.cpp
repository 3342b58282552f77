#include "common/config.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace swimcap::config {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

enum class Mode { kScheduled, kImmediate };

// A representative schema, the way a daemon maps its file onto an Options struct.
struct CameraOptions {
  std::string backend;
  std::string id;
  int fps = 25;
  std::map<std::string, std::string> options;
};
struct NodeOptions {
  std::string name;
  std::uint16_t port = 7700;
  double exposure_ms = 10.0;
  bool previews = true;
  Duration lead = Milliseconds(250);
  Mode mode = Mode::kScheduled;
  std::vector<std::string> hosts;
  std::vector<CameraOptions> cameras;
};

NodeOptions ReadNode(ConfigReader& reader) {
  NodeOptions o;
  o.name = reader.Require<std::string>("node.name");
  o.port = reader.Get<std::uint16_t>("node.port", o.port, {1024, {}});
  o.exposure_ms = reader.Get<double>("camera.exposure_ms", o.exposure_ms, {0.01, 1000.0});
  o.previews = reader.Get<bool>("camera.previews", o.previews);
  o.lead = reader.Get<Duration>("trigger.lead", o.lead, {Duration(0), Seconds(5)});
  o.mode = reader.GetEnum("trigger.mode", o.mode, {{"scheduled", Mode::kScheduled}, {"immediate", Mode::kImmediate}});
  o.hosts = reader.GetList<std::string>("server.hosts", {});
  for (ConfigTable camera : reader.Tables("cameras")) {
    CameraOptions& c = o.cameras.emplace_back();
    c.backend = camera.Require<std::string>("backend");
    c.id = camera.Get<std::string>("id", "");
    c.fps = camera.Get<int>("fps", c.fps, {1, 240});
    c.options = camera.GetStringMap("options");
  }
  return o;
}

const char* kGoodNode = R"(# capture node at the pool
[node]
name = "poolside-1"
port = 7701

[camera]
exposure_ms = 4.5
previews = false

[trigger]
lead = "1.5s"
mode = "immediate"

[server]
hosts = ["10.0.0.1", "10.0.0.2"]

[[cameras]]
backend = "aravis"
id = "Fake_1"
fps = 50
options = { packet_size = 1400, socket_buffer = "fixed", resend = true }

[[cameras]]
backend = "sim"
)";

// Reads `text` with the node schema; returns Finish()'s status.
Status ReadNodeText(const std::string& text) {
  auto reader = ConfigReader::FromString(text, "pool/node.toml");
  if (!reader) return reader.error();
  ReadNode(*reader);
  return reader->Finish();
}

void ExpectError(const std::string& text, const std::string& expected) {
  SCOPED_TRACE(text);
  const Status status = ReadNodeText(text);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.error().code, ErrorCode::kInvalidArgument);
  EXPECT_THAT(status.error().message, HasSubstr(expected));
}

TEST(Config, ReadsARepresentativeSchema) {
  auto reader = ConfigReader::FromString(kGoodNode, "pool/node.toml");
  ASSERT_TRUE(reader.ok()) << reader.error().ToString();
  const NodeOptions o = ReadNode(*reader);
  const Status status = reader->Finish();
  ASSERT_TRUE(status.ok()) << status.error().ToString();
  EXPECT_EQ(o.name, "poolside-1");
  EXPECT_EQ(o.port, 7701);
  EXPECT_DOUBLE_EQ(o.exposure_ms, 4.5);
  EXPECT_FALSE(o.previews);
  EXPECT_EQ(o.lead, Milliseconds(1500));
  EXPECT_EQ(o.mode, Mode::kImmediate);
  EXPECT_EQ(o.hosts, (std::vector<std::string>{"10.0.0.1", "10.0.0.2"}));
  ASSERT_EQ(o.cameras.size(), 2u);
  EXPECT_EQ(o.cameras[0].backend, "aravis");
  EXPECT_EQ(o.cameras[0].fps, 50);
  EXPECT_EQ(o.cameras[0].options,
            (std::map<std::string, std::string>{{"packet_size", "1400"}, {"resend", "true"}, {"socket_buffer", "fixed"}}));
  EXPECT_EQ(o.cameras[1].backend, "sim");
  EXPECT_EQ(o.cameras[1].fps, 25);  // default
  EXPECT_TRUE(o.cameras[1].options.empty());
}

TEST(Config, DefaultsApplyWhenKeysAreAbsent) {
  auto reader = ConfigReader::FromString("[node]\nname = \"n\"\n", "node.toml");
  ASSERT_TRUE(reader.ok());
  const NodeOptions o = ReadNode(*reader);
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(o.port, 7700);
  EXPECT_EQ(o.lead, Milliseconds(250));
  EXPECT_EQ(o.mode, Mode::kScheduled);
  EXPECT_TRUE(o.cameras.empty());
}

TEST(Config, UnknownKeysAreRejectedWithFileLineAndSuggestion) {
  std::string text = kGoodNode;
  text.replace(text.find("fps = 50"), 8, "fsp = 50");
  ExpectError(text, "pool/node.toml:20: unknown key 'cameras[0].fsp' (did you mean 'fps'?)");

  ExpectError(std::string(kGoodNode) + "\n[[cameras]]\nbackend = \"v4l2\"\nfsp = 30\n",
              "pool/node.toml:28: unknown key 'cameras[2].fsp' (did you mean 'fps'?)");
  ExpectError("[node]\nname = \"n\"\nprot = 1\n", "pool/node.toml:3: unknown key 'node.prot' (did you mean 'port'?)");
  ExpectError("[node]\nname = \"n\"\n[nodes]\nx = 1\n", "pool/node.toml:3: unknown key 'nodes'");
  ExpectError("colour = \"red\"\n[node]\nname = \"n\"\n", "pool/node.toml:1: unknown key 'colour'");
  // No far-fetched suggestions.
  const Status status = ReadNodeText("[node]\nname = \"n\"\nzzzzzz = 1\n");
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, Not(HasSubstr("did you mean")));
}

TEST(Config, WrongTypesNameFileLineAndKey) {
  ExpectError("[node]\nname = 3\n", "pool/node.toml:2: key 'node.name': expected a string, got an integer (3)");
  ExpectError("[node]\nname = \"n\"\nport = \"7701\"\n",
              "pool/node.toml:3: key 'node.port': expected an integer, got a string (\"7701\")");
  ExpectError("[node]\nname = \"n\"\nport = 7701.0\n", "pool/node.toml:3: key 'node.port': expected an integer, got a float");
  ExpectError("[node]\nname = \"n\"\n[camera]\npreviews = \"yes\"\n",
              "pool/node.toml:4: key 'camera.previews': expected true or false");
  ExpectError("[node]\nname = \"n\"\n[camera]\nexposure_ms = \"4\"\n",
              "pool/node.toml:4: key 'camera.exposure_ms': expected a number");
  ExpectError("[node]\nname = \"n\"\n[trigger]\nlead = 250\n",
              "pool/node.toml:4: key 'trigger.lead': expected a duration with a unit as a string, e.g. \"250ms\"");
  ExpectError("[node]\nname = \"n\"\n[trigger]\nlead = \"250\"\n",
              "pool/node.toml:4: key 'trigger.lead': invalid duration \"250\": missing unit");
  ExpectError("[node]\nname = \"n\"\n[server]\nhosts = \"10.0.0.1\"\n",
              "pool/node.toml:4: key 'server.hosts': expected an array, got a string");
  ExpectError("[node]\nname = \"n\"\n[server]\nhosts = [\"a\", 2]\n",
              "pool/node.toml:4: key 'server.hosts[1]': expected a string, got an integer (2)");
  ExpectError("node = 5\n", "pool/node.toml:1: key 'node': expected a table, got an integer (5)");
  ExpectError("[node]\nname = \"n\"\n[cameras]\nbackend = \"sim\"\n",
              "pool/node.toml:3: key 'cameras': expected an array of tables ([[cameras]]), got a table");
  ExpectError("[node]\nname = \"n\"\n[[cameras]]\nbackend = \"sim\"\noptions = { nested = { a = 1 } }\n",
              "pool/node.toml:5: key 'cameras[0].options.nested': expected a string, number or boolean, got a table");
}

TEST(Config, OutOfRangeValuesNameFileLineAndKey) {
  ExpectError("[node]\nname = \"n\"\nport = 80\n", "pool/node.toml:3: key 'node.port': must be in [1024, 65535], got 80");
  ExpectError("[node]\nname = \"n\"\nport = 70000\n",
              "pool/node.toml:3: key 'node.port': must be in [1024, 65535], got 70000");
  ExpectError("[node]\nname = \"n\"\n[camera]\nexposure_ms = 0.0\n",
              "pool/node.toml:4: key 'camera.exposure_ms': must be in [0.01, 1000], got 0");
  ExpectError("[node]\nname = \"n\"\n[camera]\nexposure_ms = nan\n",
              "pool/node.toml:4: key 'camera.exposure_ms': must be a finite number");
  ExpectError("[node]\nname = \"n\"\n[camera]\nexposure_ms = 1e999\n", "key 'camera.exposure_ms': must be a finite number");
  ExpectError("[node]\nname = \"n\"\nport = 99999999999999999999\n",
              "pool/node.toml:3: key 'node.port': integer out of the 64-bit range");
  ExpectError("[node]\nname = \"n\"\n[trigger]\nlead = \"6s\"\n",
              "pool/node.toml:4: key 'trigger.lead': must be in [0s, 5s], got 6s");
  ExpectError("[node]\nname = \"n\"\n[trigger]\nlead = \"-1ms\"\n", "got -1ms");
  ExpectError("[node]\nname = \"n\"\n[[cameras]]\nbackend = \"sim\"\nfps = 500\n",
              "pool/node.toml:5: key 'cameras[0].fps': must be in [1, 240], got 500");
  ExpectError("[node]\nname = \"n\"\n[trigger]\nmode = \"scheduld\"\n",
              "pool/node.toml:4: key 'trigger.mode': must be one of 'scheduled', 'immediate', got 'scheduld' (did you mean 'scheduled'?)");
}

TEST(Config, MissingRequiredKeys) {
  ExpectError("[node]\nport = 7701\n", "pool/node.toml:1: key 'node.name': missing required key");
  ExpectError("[camera]\npreviews = true\n", "pool/node.toml: key 'node.name': missing required key");
  ExpectError("[node]\nname = \"n\"\n\n[[cameras]]\nid = \"x\"\n",
              "pool/node.toml:4: key 'cameras[0].backend': missing required key");
}

TEST(Config, MalformedSyntaxNamesFileAndLine) {
  const std::pair<std::string, std::string> cases[] = {
      {"[node]\nname = \"n\"\nport = \n", "pool/node.toml:3: TOML syntax error: missing value after key-value separator"},
      {"[node]\nname = \"n\n", "pool/node.toml:2: TOML syntax error"},
      {"[node\nname = \"n\"\n", "pool/node.toml:1: TOML syntax error"},
      {"[node]\nname = \"a\"\nname = \"b\"\n", "pool/node.toml:3: TOML syntax error: value (\"name\") already exists"},
      {"[node]\n[node]\n", "pool/node.toml:2: TOML syntax error"},
      {"x = [1, 2\ny = 3\n", "pool/node.toml:"},
      {"= 3\n", "pool/node.toml:1: TOML syntax error"},
  };
  for (const auto& [text, expected] : cases) {
    auto reader = ConfigReader::FromString(text, "pool/node.toml");
    ASSERT_FALSE(reader.ok()) << text;
    EXPECT_THAT(reader.error().message, HasSubstr(expected)) << text;
  }
  // Invalid UTF-8 is rejected before toml11 sees it (toml11 3.7 overflows its buffer on it
  // inside literal strings; found by fuzz_config).
  for (const std::string& bad : {std::string("a = 1\ns = 'l\xC1iteral'\n"), std::string("a = 1\ns = '''\xC1'''\n"),
                                std::string("a = 1\ns = \"\xED\xA0\x80\"\n"), std::string("a = 1\ns = \"\xE2\x82\"\n"),
                                std::string("a = 1\ns = \"\xF4\x90\x80\x80\"\n")}) {
    auto r = ConfigReader::FromString(bad, "pool/node.toml");
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_THAT(r.error().message, HasSubstr("pool/node.toml:2: not valid UTF-8")) << bad;
  }
  auto utf8 = ConfigReader::FromString("s = 'caf\xC3\xA9 \xF0\x9F\x8F\x8A'\n", "pool/node.toml");
  ASSERT_TRUE(utf8.ok()) << utf8.error().ToString();
  EXPECT_EQ(utf8->Get<std::string>("s", ""), "caf\xC3\xA9 \xF0\x9F\x8F\x8A");

  std::string deep = "x = " + std::string(100, '[') + std::string(100, ']') + "\n";
  auto reader = ConfigReader::FromString("a = 1\n" + deep, "pool/node.toml");
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.error().message, HasSubstr("pool/node.toml:2: arrays and tables nested deeper than 64 levels"));
  // Brackets inside strings and comments do not count.
  auto fine = ConfigReader::FromString("s = \"" + std::string(100, '[') + "\" # " + std::string(100, '{') + "\n",
                                       "pool/node.toml");
  EXPECT_TRUE(fine.ok());
}

TEST(Config, AllErrorsAreReportedAtOnceSortedByLine) {
  const Status status = ReadNodeText("[node]\nport = 1\n[camera]\nexposure_ms = \"x\"\ntypo = 2\n");
  ASSERT_FALSE(status.ok());
  const std::string& m = status.error().message;
  const auto line1 = m.find("pool/node.toml:1: key 'node.name'");
  const auto line2 = m.find("pool/node.toml:2: key 'node.port'");
  const auto line4 = m.find("pool/node.toml:4: key 'camera.exposure_ms'");
  const auto line5 = m.find("pool/node.toml:5: unknown key 'camera.typo'");
  ASSERT_NE(line1, std::string::npos) << m;
  ASSERT_NE(line2, std::string::npos) << m;
  ASSERT_NE(line4, std::string::npos) << m;
  ASSERT_NE(line5, std::string::npos) << m;
  EXPECT_LT(line1, line2);
  EXPECT_LT(line2, line4);
  EXPECT_LT(line4, line5);
  EXPECT_EQ(std::count(m.begin(), m.end(), '\n'), 3);
}

TEST(Config, CustomChecksAndHelpers) {
  auto reader = ConfigReader::FromString("[camera]\nwidth = 721\nheight = 576\n", "node.toml");
  ASSERT_TRUE(reader.ok());
  ConfigTable camera = reader->Table("camera");
  EXPECT_TRUE(camera.present());
  EXPECT_FALSE(reader->Table("absent").present());
  EXPECT_EQ(reader->Table("absent").Get<int>("x", 7), 7);
  EXPECT_TRUE(camera.Has("width"));
  EXPECT_FALSE(camera.Has("depth"));
  EXPECT_EQ(camera.Keys(), (std::vector<std::string>{"height", "width"}));
  EXPECT_EQ(camera.PathOf("width"), "camera.width");
  const int width = camera.Require<int>("width");
  camera.Get<int>("height", 0);
  if (width % 2 != 0) camera.Fail("width", "must be even for 4:2:0");
  camera.Fail("depth", "needed when width is odd");
  EXPECT_FALSE(reader->ok());
  const Status status = reader->Finish();
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, HasSubstr("node.toml:2: key 'camera.width': must be even for 4:2:0"));
  EXPECT_THAT(status.error().message, HasSubstr("node.toml:1: key 'camera.depth': needed when width is odd"));
  EXPECT_FALSE(reader->Finish().ok());  // idempotent
}

TEST(Config, OptionalAndRequiredTables) {
  auto reader = ConfigReader::FromString("[a]\nx = 1\n", "c.toml");
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(reader->GetOptional<int>("a.x"), std::optional<int>(1));
  EXPECT_EQ(reader->GetOptional<int>("a.y"), std::nullopt);
  EXPECT_EQ(reader->RequireTable("a").Get<int>("x", 0), 1);
  reader->RequireTable("b");
  EXPECT_EQ(reader->RequireList<int>("a.list").size(), 0u);
  const Status status = reader->Finish();
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, HasSubstr("c.toml: key 'b': missing required key"));
  EXPECT_THAT(status.error().message, HasSubstr("c.toml:1: key 'a.list': missing required key"));
}

TEST(Config, FromFile) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("swimcap-config-test-" + std::to_string(::getpid()) + ".toml")).string();
  {
    std::ofstream out(path);
    out << "[node]\nname = \"n\"\nport = 1\n";
  }
  auto reader = ConfigReader::FromFile(path);
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(reader->source_name(), path);
  ReadNode(*reader);
  const Status status = reader->Finish();
  std::filesystem::remove(path);
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, HasSubstr(path + ":3: key 'node.port'"));

  auto missing = ConfigReader::FromFile("/nonexistent/node.toml");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(missing.error().message, HasSubstr("/nonexistent/node.toml"));
}

Result<NodeOptions> LoadNodeOptions(const std::string& text) {
  SWIMCAP_ASSIGN_OR_RETURN(ConfigReader reader, ConfigReader::FromString(text, "node.toml"));
  NodeOptions o = ReadNode(reader);
  SWIMCAP_RETURN_IF_ERROR(reader.Finish());
  return o;
}

TEST(Config, WorksWithResultMacros) {
  auto good = LoadNodeOptions(kGoodNode);
  ASSERT_TRUE(good.ok()) << good.error().ToString();
  EXPECT_EQ(good->cameras.size(), 2u);
  auto bad = LoadNodeOptions("[node]\nname = 1\n");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.error().message, HasSubstr("node.toml:2: key 'node.name'"));
  auto syntax = LoadNodeOptions("[node\n");
  ASSERT_FALSE(syntax.ok());
  EXPECT_THAT(syntax.error().message, HasSubstr("node.toml:1: TOML syntax error"));
  // Signed ranges open on one side.
  auto reader = ConfigReader::FromString("b = -5\n", "c.toml");
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(reader->Get<std::int64_t>("b", 0, {0, {}}), 0);
  EXPECT_THAT(reader->Finish().error().message, HasSubstr("c.toml:1: key 'b': must be at least 0, got -5"));
}

TEST(Duration, ParsesUnitsExactly) {
  const std::pair<const char*, std::int64_t> good[] = {
      {"250ms", 250000000},      {"1.5s", 1500000000},        {"2min", 120000000000},
      {"1h", 3600000000000},     {"100us", 100000},           {"100\xC2\xB5s", 100000},
      {"7ns", 7},                {"0", 0},                    {"0.0s", 0},
      {" 40 ms ", 40000000},     {"-3ms", -3000000},          {"+3ms", 3000000},
      {".5s", 500000000},        {"0.000000001s", 1},         {"9223372036s", 9223372036000000000},
      {"1.000000001s", 1000000001},
  };
  for (const auto& [text, ns] : good) {
    auto d = ParseDuration(text);
    ASSERT_TRUE(d.ok()) << text << ": " << d.error().message;
    EXPECT_EQ(d->count(), ns) << text;
  }
  const std::pair<const char*, const char*> bad[] = {
      {"", "expected a number"},           {"ms", "expected a number"},
      {"250", "missing unit"},             {"1.5", "missing unit"},
      {"3 parsecs", "unknown unit 'parsecs'"}, {"1.0000000001s", "finer than 1 ns"},
      {"0.5ns", "finer than 1 ns"},        {"9223372037s", "too large"},
      {"99999999999999999999ns", "too large"}, {"1.2.3s", "unknown unit '.3s'"},
  };
  for (const auto& [text, message] : bad) {
    auto d = ParseDuration(text);
    ASSERT_FALSE(d.ok()) << text;
    EXPECT_THAT(d.error().message, HasSubstr(message)) << text;
    EXPECT_THAT(d.error().message, HasSubstr(std::string("\"") + text + "\"")) << text;
  }
}

TEST(Duration, FormatsWithTheLargestExactUnit) {
  EXPECT_EQ(FormatDurationForConfig(Milliseconds(250)), "250ms");
  EXPECT_EQ(FormatDurationForConfig(Milliseconds(1500)), "1500ms");
  EXPECT_EQ(FormatDurationForConfig(Seconds(120)), "2min");
  EXPECT_EQ(FormatDurationForConfig(Seconds(7200)), "2h");
  EXPECT_EQ(FormatDurationForConfig(Duration(0)), "0s");
  EXPECT_EQ(FormatDurationForConfig(Duration(-1001)), "-1001ns");
  for (const Duration d : {Milliseconds(250), Microseconds(3), Seconds(61), Duration(123456789)}) {
    EXPECT_EQ(ParseDuration(FormatDurationForConfig(d)).value(), d);
  }
}

}  // namespace
}  // namespace swimcap::config

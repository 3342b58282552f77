// The dv1394 backend through the registry. Without a FireWire controller (/dev/fw*, none
// on this machine) enumeration is empty and creation says why; the bus part skips loudly.
#include <filesystem>

#include <gtest/gtest.h>

#include "capture/camera.h"

namespace swimcap::capture {
namespace {

bool HaveFirewire() {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    if (e.path().filename().string().rfind("fw", 0) == 0) return true;
  }
  return false;
}

TEST(Dv1394Backend, EnumerateAndCreateWithoutHardware) {
  auto backend = BackendRegistry::Instance().Create("dv1394");
  ASSERT_TRUE(backend.ok()) << backend.error().ToString();
  auto devices = (*backend)->Enumerate({});
  ASSERT_TRUE(devices.ok()) << devices.error().ToString();
  auto bad = (*backend)->Create("not-a-guid", {});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("not a FireWire GUID"), std::string::npos);
  EXPECT_FALSE((*backend)->Create("0x0080880312345678", {{"fps", "25"}}).ok());
  if (HaveFirewire()) GTEST_SKIP() << "FireWire present: the no-hardware expectations do not apply";
  EXPECT_TRUE(devices->empty());
  auto none = (*backend)->Create("0x0080880312345678", {});
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.error().code, ErrorCode::kNotFound);
  EXPECT_NE(none.error().message.find("/dev/fw"), std::string::npos);
}

TEST(Dv1394Backend, ReceivesFromARealConverter) {
  if (!HaveFirewire()) {
    GTEST_SKIP() << "no FireWire controller (/dev/fw*) on this machine: CMP connection, "
                    "iec61883 reception and bus-reset handling are untested here";
  }
  auto backend = BackendRegistry::Instance().Create("dv1394");
  ASSERT_TRUE(backend.ok());
  auto devices = (*backend)->Enumerate({});
  ASSERT_TRUE(devices.ok()) << devices.error().ToString();
  if (devices->empty()) GTEST_SKIP() << "FireWire present but no DV source on the bus";
  auto camera = (*backend)->Create(devices->front().id, {});
  ASSERT_TRUE(camera.ok()) << camera.error().ToString();
  EXPECT_TRUE((*camera)->Open(devices->front().formats.front()).ok());
  (*camera)->Close();
}

}  // namespace
}  // namespace swimcap::capture

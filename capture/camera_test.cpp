#include "capture/camera.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace swimcap::capture {
namespace {

TEST(PixelFormat, NamesRoundTrip) {
  for (auto f : {PixelFormat::kMono8, PixelFormat::kRgb24, PixelFormat::kBgr24,
                 PixelFormat::kYuv420p, PixelFormat::kYuyv422, PixelFormat::kUyvy422,
                 PixelFormat::kMjpeg, PixelFormat::kDv}) {
    auto parsed = ParsePixelFormat(PixelFormatName(f));
    ASSERT_TRUE(parsed.ok()) << PixelFormatName(f);
    EXPECT_EQ(*parsed, f);
  }
  EXPECT_EQ(*ParsePixelFormat("Mono8"), PixelFormat::kMono8);
  EXPECT_EQ(*ParsePixelFormat("YUYV"), PixelFormat::kYuyv422);
}

TEST(PixelFormat, UnknownNameIsAClearError) {
  auto parsed = ParsePixelFormat("rgb565");
  ASSERT_FALSE(parsed.ok());
  EXPECT_EQ(parsed.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(parsed.error().message.find("'rgb565'"), std::string::npos);
  EXPECT_NE(parsed.error().message.find("yuv420p"), std::string::npos);
}

TEST(FieldOrder, NamesRoundTrip) {
  for (auto o : {FieldOrder::kProgressive, FieldOrder::kTopFirst, FieldOrder::kBottomFirst,
                 FieldOrder::kUnknown}) {
    EXPECT_EQ(*ParseFieldOrder(FieldOrderName(o)), o);
  }
  EXPECT_EQ(*ParseFieldOrder("bff"), FieldOrder::kBottomFirst);
  EXPECT_FALSE(ParseFieldOrder("sideways").ok());
}

TEST(Format, FrameBytesAndPeriod) {
  Format pal{PixelFormat::kYuv420p, 720, 576, 25, 1, FieldOrder::kBottomFirst};
  EXPECT_EQ(FrameBytes(pal), 720u * 576u * 3u / 2u);
  EXPECT_EQ(pal.FramePeriod(), Milliseconds(40));
  EXPECT_EQ(pal.ToString(), "yuv420p 720x576 25/1 fps bottom-first");
  Format odd{PixelFormat::kYuv420p, 5, 3, 30000, 1001, FieldOrder::kProgressive};
  EXPECT_EQ(FrameBytes(odd), 15u + 2u * 3u * 2u);
  EXPECT_EQ(odd.FramePeriod(), Nanoseconds(33366667));
  EXPECT_EQ(FrameBytes(Format{PixelFormat::kMono8, 512, 512, 50, 1, FieldOrder::kProgressive}),
            512u * 512u);
  EXPECT_EQ(FrameBytes(Format{PixelFormat::kUyvy422, 4, 2, 25, 1, FieldOrder::kProgressive}), 16u);
  EXPECT_EQ(FrameBytes(Format{PixelFormat::kDv, 720, 576, 25, 1, FieldOrder::kBottomFirst}), 0u);
  EXPECT_TRUE(IsCompressed(PixelFormat::kMjpeg));
  EXPECT_FALSE(IsCompressed(PixelFormat::kRgb24));
}

TEST(Format, CheckRejectsBadValues) {
  EXPECT_TRUE((Format{PixelFormat::kMono8, 8, 8, 25, 1, FieldOrder::kProgressive}).Check().ok());
  EXPECT_FALSE((Format{PixelFormat::kMono8, 0, 8, 25, 1, FieldOrder::kProgressive}).Check().ok());
  EXPECT_FALSE((Format{PixelFormat::kMono8, 8, 8, 0, 1, FieldOrder::kProgressive}).Check().ok());
  EXPECT_FALSE((Format{PixelFormat::kYuyv422, 7, 8, 25, 1, FieldOrder::kProgressive}).Check().ok());
}

class NullBackend : public CameraBackend {
 public:
  std::string name() const override { return "registry-test"; }
  Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions&) override {
    return std::vector<DeviceInfo>{DeviceInfo{"registry-test", "0", "m", "v", "s", {}}};
  }
  Result<std::unique_ptr<Camera>> Create(const std::string& id, const DeviceOptions&) override {
    return MakeError(ErrorCode::kNotFound, "no camera '{}'", id);
  }
};

}  // namespace

// The macro is used the way a backend .cpp uses it: in the backend's namespace.
SWIMCAP_REGISTER_CAMERA_BACKEND("registry-test", NullBackend)

namespace {

TEST(BackendRegistry, StaticRegistrationIsFound) {
  auto names = BackendRegistry::Instance().Names();
  EXPECT_NE(std::find(names.begin(), names.end(), "registry-test"), names.end());
  auto backend = BackendRegistry::Instance().Create("registry-test");
  ASSERT_TRUE(backend.ok());
  EXPECT_EQ((*backend)->name(), "registry-test");
  auto devices = (*backend)->Enumerate({});
  ASSERT_TRUE(devices.ok());
  EXPECT_EQ(devices->size(), 1u);
}

TEST(BackendRegistry, UnknownBackendNamesTheAvailableOnes) {
  auto backend = BackendRegistry::Instance().Create("nonesuch");
  ASSERT_FALSE(backend.ok());
  EXPECT_EQ(backend.error().code, ErrorCode::kNotFound);
  EXPECT_NE(backend.error().message.find("registry-test"), std::string::npos);
}

}  // namespace
}  // namespace swimcap::capture

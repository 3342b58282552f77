// libusb hotplug without devices: registration either works (and the monitor starts and
// stops cleanly, reporting only cameras) or fails with a clear kUnsupported/kUnavailable.
#include "capture/backends/hotplug/usb_hotplug.h"

#include <libusb.h>

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

namespace swimcap::capture {
namespace {

TEST(UsbHotplug, CameraClassification) {
  EXPECT_TRUE(IsCameraInterfaceSet({{0x0E, 0x01}, {0x0E, 0x02}}));  // UVC control + streaming
  EXPECT_TRUE(IsCameraInterfaceSet({{0x01, 0x01}, {0x0E, 0x02}}));  // audio + video
  EXPECT_TRUE(IsCameraInterfaceSet({{0xEF, 0x05}}));                // USB3 Vision
  EXPECT_FALSE(IsCameraInterfaceSet({{0x08, 0x06}}));               // mass storage
  EXPECT_FALSE(IsCameraInterfaceSet({{0xEF, 0x02}}));               // misc, not U3V
  EXPECT_FALSE(IsCameraInterfaceSet({}));
}

TEST(UsbHotplug, EventText) {
  UsbDeviceEvent e;
  e.vendor_id = 0x046d;
  e.product_id = 0x0825;
  e.bus = 1;
  e.port_path = {1, 4};
  e.camera = true;
  EXPECT_EQ(e.ToString(), "arrived 046d:0825 bus 1 port 1.4 (camera)");
  e.kind = UsbDeviceEvent::Kind::kLeft;
  e.camera = false;
  e.port_path.clear();
  EXPECT_EQ(e.ToString(), "left 046d:0825 bus 1 port ?");
}

TEST(UsbHotplug, RegistersOrSaysWhyNot) {
  std::atomic<int> events{0};
  auto monitor = UsbHotplugMonitor::Start([&](const UsbDeviceEvent&) { ++events; },
                                          UsbHotplugMonitor::Options{});
  if (!monitor.ok()) {
    const auto code = monitor.error().code;
    EXPECT_TRUE(code == ErrorCode::kUnsupported || code == ErrorCode::kUnavailable)
        << monitor.error().ToString();
    EXPECT_NE(monitor.error().message.find("usb hotplug"), std::string::npos);
    if (code == ErrorCode::kUnsupported) {
      EXPECT_FALSE(libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) &&
                   monitor.error().message.find("NOT_SUPPORTED") == std::string::npos)
          << monitor.error().message;
    }
    GTEST_SKIP() << "hotplug not available here: " << monitor.error().message;
  }
  // Registered: with no USB cameras on this machine, enumeration reports none.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  (*monitor)->Stop();
  (*monitor)->Stop();  // idempotent
  EXPECT_EQ((*monitor)->events_reported(), static_cast<std::uint64_t>(events.load()));
  std::printf("hotplug registered; %d camera event(s) while enumerating\n", events.load());
}

}  // namespace
}  // namespace swimcap::capture

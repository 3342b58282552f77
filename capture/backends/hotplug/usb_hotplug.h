// USB camera attach/detach events through libusb's hotplug API, for the client's device
// manager (logged now; reported to the server later). Public header of
// swimcap::capture_usb_hotplug; it does not depend on any camera backend.
//
// A "camera" here is a device with a USB Video Class interface (class 0x0E: webcams,
// HDMI/analog grabbers) or a USB3 Vision interface (misc class 0xEF, subclass 0x05).
//
//   auto monitor = UsbHotplugMonitor::Start([](const UsbDeviceEvent& e) { ... }, {});
//   if (!monitor) log->warn("{}", monitor.error().message);   // e.g. not supported
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "common/time.h"

namespace swimcap::capture {

struct UsbDeviceEvent {
  enum class Kind { kArrived, kLeft };
  Kind kind = Kind::kArrived;
  std::uint16_t vendor_id = 0;
  std::uint16_t product_id = 0;
  std::uint8_t bus = 0;
  std::uint8_t address = 0;
  std::vector<std::uint8_t> port_path;  ///< ports from the root hub, e.g. {1, 4}
  bool camera = false;                  ///< has a UVC or USB3 Vision interface
  MonotonicTime when;                   ///< when the event thread saw it

  /// "arrived 046d:0825 bus 1 port 1.4 (camera)"
  std::string ToString() const;
};

/// A device is a camera if any interface is UVC (0x0E) or USB3 Vision (0xEF/0x05).
/// interface_classes: (class, subclass) per interface.
bool IsCameraInterfaceSet(const std::vector<std::pair<std::uint8_t, std::uint8_t>>& interface_classes);

class UsbHotplugMonitor {
 public:
  using Callback = std::function<void(const UsbDeviceEvent&)>;

  struct Options {
    /// Report devices present at start as arrivals (LIBUSB_HOTPLUG_ENUMERATE).
    bool enumerate_present = true;
    /// Report every USB device, not only cameras (diagnostics).
    bool all_devices = false;
  };

  /// Registers the hotplug callback and starts the event thread. Errors: kUnsupported when
  /// this libusb/platform has no hotplug (LIBUSB_ERROR_NOT_SUPPORTED), kUnavailable when
  /// libusb cannot initialize (no usbfs). The callback runs on the event thread; it must
  /// not block for long.
  static Result<std::unique_ptr<UsbHotplugMonitor>> Start(Callback callback, Options options);

  virtual ~UsbHotplugMonitor() = default;
  /// Deregisters and joins the event thread; idempotent. No callback runs after it returns.
  virtual void Stop() = 0;
  virtual std::uint64_t events_reported() const = 0;
};

}  // namespace swimcap::capture

#include "capture/backends/hotplug/usb_hotplug.h"

#include <libusb.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "capture/backends/support/backend_log.h"

namespace swimcap::capture {

namespace {

spdlog::logger& Log() {
  static const auto logger = backends::MakeBackendLogger("capture.usb");
  return *logger;
}

constexpr std::uint8_t kClassMiscellaneous = 0xEF;
constexpr std::uint8_t kSubclassUsb3Vision = 0x05;

std::vector<std::pair<std::uint8_t, std::uint8_t>> InterfaceClasses(libusb_device* device) {
  std::vector<std::pair<std::uint8_t, std::uint8_t>> classes;
  libusb_config_descriptor* config = nullptr;
  if (libusb_get_active_config_descriptor(device, &config) != 0 &&
      libusb_get_config_descriptor(device, 0, &config) != 0) {
    return classes;
  }
  for (int i = 0; i < config->bNumInterfaces; ++i) {
    const libusb_interface& itf = config->interface[i];
    for (int a = 0; a < itf.num_altsetting; ++a) {
      classes.emplace_back(itf.altsetting[a].bInterfaceClass, itf.altsetting[a].bInterfaceSubClass);
    }
  }
  libusb_free_config_descriptor(config);
  return classes;
}

using DeviceKey = std::pair<std::uint8_t, std::vector<std::uint8_t>>;  // bus, port path

class LibusbHotplugMonitor final : public UsbHotplugMonitor {
 public:
  LibusbHotplugMonitor(Callback callback, Options options)
      : callback_(std::move(callback)), options_(options) {}
  ~LibusbHotplugMonitor() override { Stop(); }

  Status Init() {
    int rc = libusb_init(&context_);
    if (rc != 0) {
      context_ = nullptr;
      return MakeError(ErrorCode::kUnavailable, "usb hotplug: libusb_init: {} (no usbfs / /dev/bus/usb?)",
                       libusb_strerror(static_cast<libusb_error>(rc)));
    }
    if (!libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
      return MakeError(ErrorCode::kUnsupported,
                       "usb hotplug: this libusb build or platform has no hotplug support "
                       "(LIBUSB_CAP_HAS_HOTPLUG is false); camera attach/detach is not reported");
    }
    const int flags = options_.enumerate_present ? LIBUSB_HOTPLUG_ENUMERATE : 0;
    rc = libusb_hotplug_register_callback(
        context_,
        static_cast<libusb_hotplug_event>(LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT),
        static_cast<libusb_hotplug_flag>(flags), LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY,
        LIBUSB_HOTPLUG_MATCH_ANY, &LibusbHotplugMonitor::OnHotplug, this, &handle_);
    if (rc != LIBUSB_SUCCESS) {
      return MakeError(rc == LIBUSB_ERROR_NOT_SUPPORTED ? ErrorCode::kUnsupported : ErrorCode::kUnavailable,
                       "usb hotplug: libusb_hotplug_register_callback: {} ({})",
                       libusb_error_name(rc), libusb_strerror(static_cast<libusb_error>(rc)));
    }
    registered_ = true;
    thread_ = std::thread([this] { Loop(); });
    return OkStatus();
  }

  void Stop() override {
    stop_.store(true);
    if (context_ != nullptr && registered_) {
      // Deregistering wakes libusb_handle_events so the loop sees stop_.
      libusb_hotplug_deregister_callback(context_, handle_);
      registered_ = false;
    }
    if (thread_.joinable()) thread_.join();
    if (context_ != nullptr) {
      libusb_exit(context_);
      context_ = nullptr;
    }
  }

  std::uint64_t events_reported() const override { return reported_.load(); }

 private:
  static int LIBUSB_CALL OnHotplug(libusb_context*, libusb_device* device, libusb_hotplug_event event,
                                   void* self) {
    static_cast<LibusbHotplugMonitor*>(self)->Handle(device, event);
    return 0;  // stay registered
  }

  void Handle(libusb_device* device, libusb_hotplug_event event) {
    UsbDeviceEvent e;
    e.kind = event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED ? UsbDeviceEvent::Kind::kArrived
                                                          : UsbDeviceEvent::Kind::kLeft;
    e.when = NowMonotonic();
    e.bus = libusb_get_bus_number(device);
    e.address = libusb_get_device_address(device);
    std::uint8_t ports[8];
    const int n = libusb_get_port_numbers(device, ports, 8);
    if (n > 0) e.port_path.assign(ports, ports + n);
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(device, &desc) == 0) {
      e.vendor_id = desc.idVendor;
      e.product_id = desc.idProduct;
    }
    const DeviceKey key{e.bus, e.port_path};
    if (e.kind == UsbDeviceEvent::Kind::kArrived) {
      e.camera = IsCameraInterfaceSet(InterfaceClasses(device));
      cameras_[key] = e.camera;
    } else {
      // Descriptors of a departed device may be gone: remember what it was on arrival.
      auto it = cameras_.find(key);
      e.camera = it != cameras_.end() && it->second;
      if (it != cameras_.end()) cameras_.erase(it);
    }
    if (!e.camera && !options_.all_devices) return;
    Log().info("{}", e.ToString());
    reported_.fetch_add(1);
    if (callback_) callback_(e);
  }

  void Loop() {
    while (!stop_.load()) {
      timeval tv{0, 100000};  // 100 ms: bounds how long Stop() waits
      libusb_handle_events_timeout_completed(context_, &tv, nullptr);
    }
  }

  Callback callback_;
  Options options_;
  libusb_context* context_ = nullptr;
  libusb_hotplug_callback_handle handle_ = 0;
  bool registered_ = false;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> reported_{0};
  std::map<DeviceKey, bool> cameras_;  // event thread only
};

}  // namespace

std::string UsbDeviceEvent::ToString() const {
  std::string path;
  for (std::size_t i = 0; i < port_path.size(); ++i) {
    if (i > 0) path += '.';
    path += std::to_string(port_path[i]);
  }
  return fmt::format("{} {:04x}:{:04x} bus {} port {}{}", kind == Kind::kArrived ? "arrived" : "left",
                     vendor_id, product_id, bus, path.empty() ? "?" : path, camera ? " (camera)" : "");
}

bool IsCameraInterfaceSet(const std::vector<std::pair<std::uint8_t, std::uint8_t>>& interface_classes) {
  return std::any_of(interface_classes.begin(), interface_classes.end(), [](const auto& c) {
    return c.first == LIBUSB_CLASS_VIDEO || (c.first == kClassMiscellaneous && c.second == kSubclassUsb3Vision);
  });
}

Result<std::unique_ptr<UsbHotplugMonitor>> UsbHotplugMonitor::Start(Callback callback, Options options) {
  auto monitor = std::make_unique<LibusbHotplugMonitor>(std::move(callback), options);
  SWIMCAP_RETURN_IF_ERROR(monitor->Init());
  return std::unique_ptr<UsbHotplugMonitor>(std::move(monitor));
}

}  // namespace swimcap::capture

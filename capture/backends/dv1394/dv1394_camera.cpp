// dv1394 backend: DV from FireWire converters and camcorders (e.g. Canopus ADVC55: PAL DV,
// 25 fps, interlaced bottom field first) through libraw1394 + libiec61883.
//
// The bus delivers IEC 61883-2 packets; libiec61883's DV receiver strips the CIP header
// and hands us each packet's 480-byte payload with the number of packets it dropped. The
// DIF frames are assembled and checked by DifFrameAssembler (pure, tested with real DV)
// and passed on untouched. One grab thread per camera runs the raw1394 event loop; every
// iec61883 callback and the bus-reset handler run on it, so the sink sees one thread.
//
// Device ids are the node's 64-bit GUID ("0x0080880312345678"), stable across bus resets
// and re-plugging, unlike node ids.
#include <libiec61883/iec61883.h>
#include <libraw1394/csr.h>
#include <libraw1394/raw1394.h>
#include <netinet/in.h>
#include <poll.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <thread>

#include <fmt/format.h>

#include "capture/backends/dv1394/dif_frame_assembler.h"
#include "capture/backends/support/backend_log.h"
#include "capture/camera.h"

namespace swimcap::capture::dv1394 {

namespace {

spdlog::logger& Log() {
  static const auto logger = backends::MakeBackendLogger("capture.dv1394");
  return *logger;
}

constexpr nodeaddr_t kConfigRomGuidHi = CSR_REGISTER_BASE + CSR_CONFIG_ROM + 0x0C;
constexpr nodeaddr_t kConfigRomGuidLo = CSR_REGISTER_BASE + CSR_CONFIG_ROM + 0x10;
constexpr nodeaddr_t kOutputMasterPlug = CSR_REGISTER_BASE + 0x900;  // oMPR (IEC 61883-1)
constexpr nodeid_t kLocalBus = 0xFFC0;

bool HaveFirewireNodes() {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    if (entry.path().filename().string().rfind("fw", 0) == 0) return true;
  }
  return false;
}

struct BusNode {
  int port = 0;
  nodeid_t node = 0;
  std::uint64_t guid = 0;
  int output_plugs = 0;
};

std::string GuidString(std::uint64_t guid) { return fmt::format("0x{:016x}", guid); }

/// Non-local nodes with at least one output plug (DV sources), on every port.
Result<std::vector<BusNode>> ScanBus() {
  std::vector<BusNode> nodes;
  if (!HaveFirewireNodes()) return nodes;  // no FireWire controller: nothing to list
  raw1394handle_t handle = raw1394_new_handle();
  if (handle == nullptr) {
    return MakeError(ErrorCode::kUnavailable, "dv1394: raw1394_new_handle: {} (permissions on /dev/fw*?)",
                     std::strerror(errno));
  }
  raw1394_portinfo ports[16];
  const int n_ports = raw1394_get_port_info(handle, ports, 16);
  for (int port = 0; port < n_ports && port < 16; ++port) {
    if (raw1394_set_port(handle, port) < 0) continue;
    const int count = raw1394_get_nodecount(handle);
    const nodeid_t local = raw1394_get_local_id(handle);
    for (int i = 0; i < count; ++i) {
      const nodeid_t node = static_cast<nodeid_t>(kLocalBus | i);
      if (node == local) continue;
      quadlet_t hi = 0, lo = 0, ompr = 0;
      if (raw1394_read(handle, node, kConfigRomGuidHi, 4, &hi) < 0 ||
          raw1394_read(handle, node, kConfigRomGuidLo, 4, &lo) < 0) {
        continue;
      }
      BusNode n;
      n.port = port;
      n.node = node;
      n.guid = (static_cast<std::uint64_t>(ntohl(hi)) << 32) | ntohl(lo);
      if (raw1394_read(handle, node, kOutputMasterPlug, 4, &ompr) == 0) {
        n.output_plugs = static_cast<int>(ntohl(ompr) & 0x1F);
      }
      if (n.output_plugs > 0) nodes.push_back(n);
    }
  }
  raw1394_destroy_handle(handle);
  return nodes;
}

Format PalDv() {
  Format f;
  f.pixel_format = PixelFormat::kDv;
  f.width = 720;
  f.height = 576;
  f.rate_num = 25;
  f.rate_den = 1;
  f.field_order = FieldOrder::kBottomFirst;  // IEC 61834: DV stores the bottom field first
  return f;
}

Format NtscDv() {
  Format f = PalDv();
  f.height = 480;
  f.rate_num = 30000;
  f.rate_den = 1001;
  return f;
}

enum class State { kClosed, kOpened, kStreaming };

class Dv1394Camera final : public Camera {
 public:
  Dv1394Camera(DeviceInfo info, std::uint64_t guid, int stall_timeout_ms)
      : info_(std::move(info)), guid_(guid), stall_timeout_ms_(stall_timeout_ms) {}
  ~Dv1394Camera() override { Close(); }

  const DeviceInfo& info() const override { return info_; }
  Format format() const override { return format_; }
  CameraStats stats() const override {
    return CameraStats{delivered_.load(), dropped_.load(), damaged_.load()};
  }

  Status Open(const Format& requested) override {
    if (state_ != State::kClosed) return MakeError(ErrorCode::kState, "dv1394 {}: already open", info_.id);
    if (requested.pixel_format != PixelFormat::kDv) {
      return MakeError(ErrorCode::kUnsupported, "dv1394 {}: only pixel format dv is offered (asked {})",
                       info_.id, PixelFormatName(requested.pixel_format));
    }
    // The converter decides PAL or NTSC; the first frame header confirms it.
    format_ = requested.height == 480 ? NtscDv() : PalDv();
    SWIMCAP_RETURN_IF_ERROR(Locate());
    state_ = State::kOpened;
    return OkStatus();
  }

  Status Start(FrameSink* sink) override {
    if (state_ != State::kOpened) return MakeError(ErrorCode::kState, "dv1394 {}: Start() needs an opened, stopped camera", info_.id);
    if (sink == nullptr) return MakeError(ErrorCode::kInvalidArgument, "dv1394 {}: Start() without a sink", info_.id);
    handle_ = raw1394_new_handle_on_port(port_);
    if (handle_ == nullptr) return MakeError(ErrorCode::kUnavailable, "dv1394 {}: raw1394 handle on port {}: {}", info_.id, port_, std::strerror(errno));
    raw1394_set_userdata(handle_, this);
    raw1394_set_bus_reset_handler(handle_, &Dv1394Camera::OnBusReset);
    oplug_ = -1;
    iplug_ = -1;
    bandwidth_ = 0;
    channel_ = iec61883_cmp_connect(handle_, node_, &oplug_, raw1394_get_local_id(handle_), &iplug_, &bandwidth_);
    if (channel_ < 0) {
      // Broadcast channel 63 is what most converters use when no connection is made.
      Log().warn("{}: CMP connection failed; listening on broadcast channel 63", info_.id);
      channel_ = 63;
      connected_ = false;
    } else {
      connected_ = true;
    }
    dv_ = iec61883_dv_recv_init(handle_, &Dv1394Camera::OnPacket, this);
    if (dv_ == nullptr || iec61883_dv_recv_start(dv_, channel_) < 0) {
      Release();
      return MakeError(ErrorCode::kUnavailable, "dv1394 {}: starting DV reception on channel {}: {}", info_.id, channel_, std::strerror(errno));
    }
    assembler_ = DifFrameAssembler();
    sequence_ = 0;
    sink_ = sink;
    stop_.store(false);
    state_ = State::kStreaming;
    grab_thread_ = std::thread([this] { GrabLoop(); });
    Log().info("{}: receiving DV on channel {} (node 0x{:04x}, plug {})", info_.id, channel_, node_, oplug_);
    return OkStatus();
  }

  Status Stop() override {
    if (state_ != State::kStreaming) return MakeError(ErrorCode::kState, "dv1394 {}: Stop() while not streaming", info_.id);
    stop_.store(true);
    if (grab_thread_.joinable()) grab_thread_.join();
    std::vector<AssembledDvFrame> tail;
    assembler_.Flush(&tail);
    for (auto& f : tail) Deliver(std::move(f));
    const auto& s = assembler_.stats();
    Log().info("{}: stopped: {} complete, {} damaged, {} lost frames; {} packets, {} reported lost",
               info_.id, s.frames_complete, s.frames_damaged, s.frames_lost, s.packets, s.packets_lost_reported);
    Release();
    sink_ = nullptr;
    state_ = State::kOpened;
    return OkStatus();
  }

  void Close() override {
    if (state_ == State::kStreaming) (void)Stop();
    state_ = State::kClosed;
  }

 private:
  /// Finds the node with our GUID now (node ids change with every bus reset).
  Status Locate() {
    SWIMCAP_ASSIGN_OR_RETURN(auto nodes, ScanBus());
    for (const auto& n : nodes) {
      if (n.guid == guid_) {
        port_ = n.port;
        node_ = n.node;
        return OkStatus();
      }
    }
    return MakeError(ErrorCode::kNotFound, "dv1394: no DV source with GUID {} on the bus", GuidString(guid_));
  }

  static int OnPacket(unsigned char* data, int len, unsigned int dropped, void* self) {
    auto* camera = static_cast<Dv1394Camera*>(self);
    camera->packet_frames_.clear();
    camera->assembler_.Push(std::span<const std::uint8_t>(data, static_cast<std::size_t>(len)), dropped,
                            NowMonotonic(), &camera->packet_frames_);
    for (auto& f : camera->packet_frames_) camera->Deliver(std::move(f));
    return 0;
  }

  static int OnBusReset(raw1394handle_t handle, unsigned int generation) {
    raw1394_update_generation(handle, generation);
    auto* camera = static_cast<Dv1394Camera*>(raw1394_get_userdata(handle));
    camera->bus_reset_ = true;
    return 0;
  }

  void HandleBusReset() {
    bus_reset_ = false;
    // After a reset the converter may have a new node id and its plug is broken: find it
    // by GUID and restore the connection on the same channel (IEC 61883-1 CMP).
    const nodeid_t old_node = node_;
    auto located = Locate();
    if (!located) {
      disconnected_ = true;
      Emit(CameraEventType::kDisconnected, fmt::format("bus reset: {}", located.error().message));
      return;
    }
    if (connected_) {
      const int channel = iec61883_cmp_reconnect(handle_, node_, &oplug_, raw1394_get_local_id(handle_),
                                                 &iplug_, &bandwidth_, channel_);
      if (channel != channel_) {
        Emit(CameraEventType::kError, fmt::format("bus reset: reconnecting plug failed (channel {})", channel));
        return;
      }
    }
    Emit(CameraEventType::kRecovered, fmt::format("bus reset handled (node 0x{:04x} -> 0x{:04x})", old_node, node_));
  }

  void Emit(CameraEventType type, std::string message) {
    CameraEvent event{type, std::move(message), NowMonotonic()};
    Log().warn("{}: {}", info_.id, event.message);
    sink_->OnEvent(event);
  }

  void Deliver(AssembledDvFrame&& f) {
    if (f.damaged) Log().debug("{}: frame damaged: {}", info_.id, f.damage);
    if (f.system == DvSystem::k525_60 && format_.height != 480) format_ = NtscDv();
    if (f.system == DvSystem::k625_50 && format_.height != 576) format_ = PalDv();
    Frame frame;
    frame.format = format_;
    sequence_ += f.frames_lost_before;
    frame.metadata.sequence = sequence_++;
    frame.metadata.dropped_before = f.frames_lost_before;
    if (f.frames_lost_before > 0) frame.metadata.flags |= kFrameDroppedBefore;
    if (f.damaged) frame.metadata.flags |= kFrameDamaged;
    frame.metadata.host_time = f.first_packet_time;  // user space saw the header packet
    frame.metadata.field_order = FieldOrder::kBottomFirst;
    frame.data = std::move(f.data);
    delivered_.fetch_add(1);
    if (f.damaged) damaged_.fetch_add(1);
    dropped_.fetch_add(f.frames_lost_before);
    sink_->OnFrame(std::move(frame));
  }

  void GrabLoop() {
    const Duration stall_after = Milliseconds(stall_timeout_ms_);
    MonotonicTime last_progress = NowMonotonic();
    std::uint64_t last_packets = 0;
    bool stalled = false;
    const int fd = raw1394_get_fd(handle_);
    while (!stop_.load() && !disconnected_) {
      pollfd p{fd, POLLIN | POLLPRI, 0};
      const int r = ::poll(&p, 1, 100);
      if (r < 0 && errno != EINTR) {
        disconnected_ = true;
        Emit(CameraEventType::kDisconnected, fmt::format("poll on raw1394: {}", std::strerror(errno)));
        break;
      }
      if (r > 0) {
        if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
          disconnected_ = true;
          Emit(CameraEventType::kDisconnected, "FireWire controller went away");
          break;
        }
        if (raw1394_loop_iterate(handle_) < 0 && errno != EINTR && errno != EAGAIN) {
          Emit(CameraEventType::kError, fmt::format("raw1394_loop_iterate: {}", std::strerror(errno)));
        }
      }
      if (bus_reset_) HandleBusReset();
      const auto packets = assembler_.stats().packets;
      if (packets != last_packets) {
        last_packets = packets;
        last_progress = NowMonotonic();
        if (stalled) {
          stalled = false;
          Emit(CameraEventType::kRecovered, "DV packets arriving again");
        }
      } else if (!stalled && NowMonotonic() - last_progress > stall_after) {
        stalled = true;
        Emit(CameraEventType::kStalled, fmt::format("no DV packets for {} (converter off or cable out?)",
                                                    FormatDuration(NowMonotonic() - last_progress)));
      }
    }
  }

  void Release() {
    if (dv_ != nullptr) {
      iec61883_dv_close(dv_);
      dv_ = nullptr;
    }
    if (handle_ != nullptr) {
      if (connected_ && !disconnected_) {
        iec61883_cmp_disconnect(handle_, node_, oplug_, raw1394_get_local_id(handle_), iplug_,
                                static_cast<unsigned>(channel_), static_cast<unsigned>(bandwidth_));
      }
      raw1394_destroy_handle(handle_);
      handle_ = nullptr;
    }
    connected_ = false;
  }

  DeviceInfo info_;
  std::uint64_t guid_;
  int stall_timeout_ms_;
  State state_ = State::kClosed;
  Format format_ = PalDv();
  int port_ = 0;
  nodeid_t node_ = 0;
  raw1394handle_t handle_ = nullptr;
  iec61883_dv_t dv_ = nullptr;
  int oplug_ = -1, iplug_ = -1, bandwidth_ = 0, channel_ = -1;
  bool connected_ = false;
  // Grab thread only while streaming (callbacks run inside raw1394_loop_iterate).
  DifFrameAssembler assembler_;
  std::vector<AssembledDvFrame> packet_frames_;
  std::uint64_t sequence_ = 0;
  bool bus_reset_ = false;
  bool disconnected_ = false;
  FrameSink* sink_ = nullptr;
  std::thread grab_thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> delivered_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> damaged_{0};
};

Result<int> ParseStallTimeout(const DeviceOptions& options) {
  int stall = 2000;
  for (const auto& [key, value] : options) {
    if (key == "stall_timeout_ms") {
      const char* end = value.data() + value.size();
      auto [ptr, ec] = std::from_chars(value.data(), end, stall);
      if (value.empty() || ec != std::errc() || ptr != end || stall < 100) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "dv1394 option 'stall_timeout_ms': '{}' is not an integer >= 100", value);
      }
    } else {
      return MakeError(ErrorCode::kInvalidArgument,
                       "dv1394: unknown option '{}' (known: stall_timeout_ms)", key);
    }
  }
  return stall;
}

class Dv1394Backend final : public CameraBackend {
 public:
  std::string name() const override { return "dv1394"; }

  Result<std::vector<DeviceInfo>> Enumerate(const DeviceOptions& options) override {
    if (!options.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "dv1394 enumerate: unknown option '{}' (none are known)",
                       options.begin()->first);
    }
    SWIMCAP_ASSIGN_OR_RETURN(auto nodes, ScanBus());
    std::vector<DeviceInfo> devices;
    for (const auto& n : nodes) devices.push_back(InfoFor(n.guid));
    return devices;
  }

  Result<std::unique_ptr<Camera>> Create(const std::string& device_id, const DeviceOptions& options) override {
    SWIMCAP_ASSIGN_OR_RETURN(int stall, ParseStallTimeout(options));
    std::uint64_t guid = 0;
    const char* begin = device_id.c_str();
    if (device_id.rfind("0x", 0) == 0) begin += 2;
    const char* end = device_id.c_str() + device_id.size();
    auto [ptr, ec] = std::from_chars(begin, end, guid, 16);
    if (device_id.empty() || ec != std::errc() || ptr != end) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "dv1394: device id '{}' is not a FireWire GUID (e.g. 0x0080880312345678)", device_id);
    }
    if (!HaveFirewireNodes()) {
      return MakeError(ErrorCode::kNotFound, "dv1394: no FireWire controller (/dev/fw*) for GUID {}",
                       GuidString(guid));
    }
    return std::unique_ptr<Camera>(new Dv1394Camera(InfoFor(guid), guid, stall));
  }

 private:
  static DeviceInfo InfoFor(std::uint64_t guid) {
    DeviceInfo info;
    info.backend = "dv1394";
    info.id = GuidString(guid);
    info.model = "DV source (IEC 61883-2)";
    info.vendor = fmt::format("OUI 0x{:06x}", guid >> 40);
    info.serial = info.id;
    info.formats = {PalDv(), NtscDv()};
    return info;
  }
};

}  // namespace

SWIMCAP_REGISTER_CAMERA_BACKEND("dv1394", Dv1394Backend)

}  // namespace swimcap::capture::dv1394

#include "client/record_command.h"

#include <csignal>
#include <ostream>
#include <thread>

#include <fmt/format.h>

#include "capture/recording/take_recorder.h"

namespace swimcap::client {

namespace {

using capture::BackendRegistry;
using capture::Camera;
using capture::recording::IdentityClockMapping;
using capture::recording::TakeCamera;
using capture::recording::TakeOptions;
using capture::recording::TakeRecorder;

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void OnSignal(int) { g_interrupted = 1; }

int ListDevices(const NodeConfig* node, std::ostream& out, std::ostream& err) {
  int rc = 0;
  for (const std::string& name : BackendRegistry::Instance().Names()) {
    auto backend = BackendRegistry::Instance().Create(name);
    if (!backend) {
      err << backend.error().ToString() << "\n";
      rc = 1;
      continue;
    }
    // Enumeration options differ from a camera's device options (aravis takes only
    // probe_formats), so list with the backend's defaults.
    const capture::DeviceOptions options;
    auto devices = (*backend)->Enumerate(options);
    if (!devices) {
      out << fmt::format("backend {}: {}\n", name, devices.error().ToString());
      continue;
    }
    out << fmt::format("backend {}: {} device(s)\n", name, devices->size());
    for (const auto& d : *devices) {
      out << fmt::format("  {} \"{}\" {} {} serial {}\n", d.id, d.model, d.vendor, d.backend, d.serial);
      for (const auto& f : d.formats) out << fmt::format("      {}\n", f.ToString());
      if (node) {
        for (const auto& c : node->cameras) {
          if (c.backend == name && (c.device == d.id || c.device.empty())) out << fmt::format("      -> camera '{}'\n", c.name);
        }
      }
    }
  }
  return rc;
}

}  // namespace

int RunRecord(const RecordOptions& options, std::ostream& out, std::ostream& err) {
  auto node = LoadNodeConfig(options.config_path);
  if (!node) {
    err << "swimcap-client: " << node.error().ToString() << "\n";
    return 2;
  }
  if (options.list) return ListDevices(&*node, out, err);
  if (options.take.empty()) {
    err << "swimcap-client record: --take is required\n";
    return 2;
  }
  if (!(options.seconds > 0) || options.seconds > 7 * 24 * 3600.0) {
    err << "swimcap-client record: --seconds must be in (0, 604800]\n";
    return 2;
  }

  // Open every camera before anything is created on disk: a missing device fails early.
  std::vector<std::unique_ptr<capture::CameraBackend>> backends;
  std::vector<std::unique_ptr<Camera>> cameras;
  std::vector<TakeCamera> take_cameras;
  for (const CameraConfig& c : node->cameras) {
    auto backend = BackendRegistry::Instance().Create(c.backend);
    if (!backend) {
      err << fmt::format("swimcap-client: camera '{}': {}\n", c.name, backend.error().ToString());
      return 2;
    }
    std::string device = c.device;
    if (device.empty()) {
      auto devices = (*backend)->Enumerate(c.options);
      if (!devices || devices->empty()) {
        err << fmt::format("swimcap-client: camera '{}': backend {} has no devices{}\n", c.name, c.backend,
                           devices ? "" : ": " + devices.error().ToString());
        return 2;
      }
      device = devices->front().id;
    }
    auto camera = (*backend)->Create(device, c.options);
    if (!camera) {
      err << fmt::format("swimcap-client: camera '{}': {}\n", c.name, camera.error().ToString());
      return 2;
    }
    if (Status st = (*camera)->Open(c.format); !st) {
      err << fmt::format("swimcap-client: camera '{}': cannot open {}: {}\n", c.name, c.format.ToString(),
                         st.error().ToString());
      return 2;
    }
    take_cameras.push_back(TakeCamera{c.name, camera->get(), c.recording});
    cameras.push_back(std::move(*camera));
    backends.push_back(std::move(*backend));
  }

  IdentityClockMapping clock;
  TakeOptions take;
  take.output_root = node->output_root;
  take.take = options.take;
  take.node = node->name;
  take.expected_seconds = options.seconds;
  take.reserve_bytes = node->reserve_mib << 20;
  TakeRecorder recorder(take, std::move(take_cameras), &clock);
  if (Status st = recorder.Arm(); !st) {
    err << "swimcap-client: " << st.error().ToString() << "\n";
    return 2;
  }
  // Streaming has started; keep frames from a short lead on so every camera is running.
  const SessionTime t0 = clock.ToSession(NowMonotonic() + Milliseconds(200)).time;
  const Duration length = Nanoseconds(static_cast<std::int64_t>(options.seconds * 1e9));
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  Status st = recorder.Start(t0);
  if (st) st = recorder.Stop(t0 + length);
  if (!st) {
    err << "swimcap-client: " << st.error().ToString() << "\n";
    return 2;
  }
  out << fmt::format("recording take '{}' for {} s into {}\n", options.take, options.seconds, recorder.folder());
  out.flush();
  // Wait for T1 (plus a grace for the last frames in flight), an interrupt, or every
  // camera finishing early (errors).
  const MonotonicTime deadline = clock.ToLocal(t0 + length) + Seconds(2);
  bool interrupted = false;
  while (!recorder.AllDone() && NowMonotonic() < deadline) {
    if (g_interrupted && !interrupted) {
      interrupted = true;
      err << "swimcap-client: interrupted, stopping the take\n";
      // Stop now: frames after this instant are not kept.
      for (auto& c : cameras) (void)c->Stop();
    }
    if (interrupted) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  auto result = recorder.Finish();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (!result) {
    err << "swimcap-client: " << result.error().ToString() << "\n";
    return 1;
  }
  int rc = 0;
  out << fmt::format("take {}: {}\n", result->manifest.state, result->folder);
  for (std::size_t i = 0; i < result->manifest.cameras.size(); ++i) {
    const auto& mc = result->manifest.cameras[i];
    out << fmt::format("  {}: {} frames written, dropped: {} device, {} queue-full; {} damaged; {} ({})\n", mc.name,
                       mc.frames_written, mc.drops.device, mc.drops.queue_full, mc.drops.damaged,
                       fmt::join(mc.files, ", "), mc.codec);
    if (mc.status != "ok") {
      out << fmt::format("  {}: ERROR: {}\n", mc.name, mc.error);
      rc = 1;
    }
  }
  return rc;
}

}  // namespace swimcap::client

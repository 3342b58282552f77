#include "capture/sim/sim_camera.h"

#include <time.h>

#include <cerrno>
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "capture/sim/rigs.h"

namespace swimcap::sim {

namespace {

using capture::FieldOrder;
using capture::Format;
using capture::PixelFormat;

const std::set<std::string>& CameraKeys() {
  static const std::set<std::string> keys{"rig", "scene", "motion", "motion_offset_ns", "infrared", "noise_sigma", "edge_samples",
                                          "epoch_ns", "cache_dir", "prerender_frames", "ground_truth_dir"};
  return keys;
}

constexpr const char* kTruthHeader =
    "index,sequence,delivered,true_capture_ns,true_second_field_ns,scene_time_ns,device_time_ns,true_delivery_ns,"
    "host_time_ns";

// Whether a Start() continues the ground truth already in `base`.truth.csv: the same world
// (epoch, period, motion and its offset in `base`.faults.json) and a file of this format.
// A camera started again in it (a node process restarted during a take, whose take goes
// on in a part folder) appends, so the record keeps the frames of every start: each start's
// device sequence begins at 0 again, its frames are told apart by their device timestamps.
// Anything else (a new session's world, an older or damaged file) starts a new record.
bool SameWorldRecord(const std::string& base, std::int64_t epoch_ns, std::int64_t period_ns, const std::string& motion,
                     std::int64_t motion_offset_ns) {
  std::ifstream csv(base + ".truth.csv");
  std::string header;
  if (!csv || !std::getline(csv, header) || header != kTruthHeader) return false;
  std::ifstream in(base + ".faults.json");
  if (!in) return false;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return false;
  const auto same = [&](const char* key, std::int64_t value) {
    return j.contains(key) && j[key].is_number_integer() && j[key].get<std::int64_t>() == value;
  };
  return same("epoch_ns", epoch_ns) && same("period_ns", period_ns) && same("motion_offset_ns", motion_offset_ns) &&
         j.contains("motion") && j["motion"].is_string() && j["motion"].get<std::string>() == motion;
}

Result<Rig> LoadRig(const capture::DeviceOptions& options) {
  auto it = options.find("rig");
  const std::string name = it == options.end() ? "pool6" : it->second;
  for (const auto& builtin : BuiltinRigNames()) {
    if (name == builtin) return BuiltinRig(name);
  }
  auto rig = ReadRigFile(name);
  if (!rig) return rig.error().Context("sim option 'rig'");
  return rig;
}

template <typename T>
Result<T> Number(const capture::DeviceOptions& options, const char* key, T fallback) {
  auto it = options.find(key);
  if (it == options.end()) return fallback;
  try {
    std::size_t used = 0;
    T value;
    if constexpr (std::is_floating_point_v<T>) {
      value = static_cast<T>(std::stod(it->second, &used));
    } else {
      value = static_cast<T>(std::stoll(it->second, &used));
    }
    if (used != it->second.size()) throw std::invalid_argument(it->second);
    return value;
  } catch (const std::exception&) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option '{}': '{}' is not a number", key, it->second);
  }
}

void SleepUntil(MonotonicTime when, const std::atomic<bool>& stop) {
  // Absolute sleeps on CLOCK_MONOTONIC (no drift from loop overhead), in slices of at
  // most 20 ms so Stop() is never kept waiting.
  while (!stop.load(std::memory_order_relaxed)) {
    const MonotonicTime now = NowMonotonic();
    if (now >= when) return;
    const MonotonicTime wake = std::min(when, now + Milliseconds(20));
    timespec ts{static_cast<time_t>(wake.ns() / 1000000000), static_cast<long>(wake.ns() % 1000000000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
}

std::string CameraKey(const CameraModel& c) {
  const Intrinsics& i = c.intrinsics;
  const Eigen::Vector3d r = c.cam_from_world.RotationVector();
  const Eigen::Vector3d t = c.cam_from_world.translation;
  return fmt::format("camera={} {}x{} f={:.17g},{:.17g} c={:.17g},{:.17g} k={:.17g},{:.17g},{:.17g} p={:.17g},{:.17g} "
                     "r={:.17g},{:.17g},{:.17g} t={:.17g},{:.17g},{:.17g}",
                     c.name, i.width, i.height, i.fx, i.fy, i.cx, i.cy, i.k1, i.k2, i.k3, i.p1, i.p2, r.x(), r.y(),
                     r.z(), t.x(), t.y(), t.z());
}

}  // namespace

std::vector<Format> SimFormats(const CameraModel& camera) {
  const int w = camera.intrinsics.width, h = camera.intrinsics.height;
  const bool pal = w == DvEncoder::kWidth && h == DvEncoder::kHeight;
  const FieldOrder order = pal ? FieldOrder::kBottomFirst : FieldOrder::kProgressive;
  std::vector<Format> out;
  for (PixelFormat pf : {PixelFormat::kYuv420p, PixelFormat::kRgb24, PixelFormat::kMono8}) {
    out.push_back(Format{pf, w, h, 25, 1, order});
  }
  if (pal) out.push_back(Format{PixelFormat::kDv, w, h, 25, 1, FieldOrder::kBottomFirst});
  if (!pal) out.push_back(Format{PixelFormat::kMono8, w, h, 50, 1, FieldOrder::kProgressive});
  return out;
}

Result<SimCameraConfig> SimCameraConfig::FromOptions(const std::string& device_id,
                                                     const capture::DeviceOptions& options) {
  const auto& fault_keys = ClockFaults::OptionKeys();
  for (const auto& [key, value] : options) {
    if (CameraKeys().count(key) == 0 && std::find(fault_keys.begin(), fault_keys.end(), key) == fault_keys.end()) {
      return MakeError(ErrorCode::kInvalidArgument, "sim camera '{}': unknown option '{}'", device_id, key);
    }
  }
  SimCameraConfig c;
  SWIMCAP_ASSIGN_OR_RETURN(c.rig, LoadRig(options));
  if (!c.rig.volume) return MakeError(ErrorCode::kInvalidArgument, "sim camera: the rig has no volume");
  c.camera_name = device_id;
  if (c.rig.Find(device_id) == nullptr) {
    return MakeError(ErrorCode::kNotFound, "sim camera '{}': not in the rig", device_id);
  }
  const bool lab = c.rig.volume->min().z() >= 0;
  c.scene.kind = lab ? SceneKind::kLab : SceneKind::kPool;
  c.scene.underwater_backdrop = !lab;
  if (auto it = options.find("scene"); it != options.end()) {
    auto kind = ParseSceneKind(it->second);
    if (!kind) return kind.error().Context("sim option 'scene'");
    c.scene.kind = *kind;
  }
  if (auto it = options.find("motion"); it != options.end()) c.motion = it->second;
  SWIMCAP_ASSIGN_OR_RETURN(const std::int64_t motion_offset, Number<std::int64_t>(options, "motion_offset_ns", 0));
  c.motion_offset = Nanoseconds(motion_offset);
  SWIMCAP_ASSIGN_OR_RETURN(const int infrared, Number<int>(options, "infrared", 0));
  c.scene.infrared = infrared != 0;
  SWIMCAP_ASSIGN_OR_RETURN(const std::int64_t seed, Number<std::int64_t>(options, "seed", 1));
  c.scene.seed = static_cast<std::uint64_t>(seed);
  SWIMCAP_ASSIGN_OR_RETURN(c.noise_sigma, Number<double>(options, "noise_sigma", 1.0));
  SWIMCAP_ASSIGN_OR_RETURN(c.edge_samples, Number<int>(options, "edge_samples", 4));
  if (options.count("epoch_ns") != 0) {
    SWIMCAP_ASSIGN_OR_RETURN(const std::int64_t epoch, Number<std::int64_t>(options, "epoch_ns", 0));
    c.epoch = MonotonicTime::FromNs(epoch);
  }
  if (auto it = options.find("cache_dir"); it != options.end()) c.cache_dir = it->second;
  SWIMCAP_ASSIGN_OR_RETURN(c.prerender_frames, Number<std::int64_t>(options, "prerender_frames", 0));
  if (c.prerender_frames < 0 || c.prerender_frames > 100000) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option 'prerender_frames' {} outside [0, 100000]",
                     c.prerender_frames);
  }
  if (c.prerender_frames > 0 && c.cache_dir.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option 'prerender_frames' needs 'cache_dir'");
  }
  if (auto it = options.find("ground_truth_dir"); it != options.end()) c.ground_truth_dir = it->second;
  SWIMCAP_ASSIGN_OR_RETURN(c.faults, ClockFaults::FromOptions(options));
  if (!(c.noise_sigma >= 0 && c.noise_sigma <= 50)) {
    return MakeError(ErrorCode::kInvalidArgument, "sim option 'noise_sigma' {} outside [0, 50]", c.noise_sigma);
  }
  SWIMCAP_RETURN_IF_ERROR(c.scene.Check());
  return c;
}

SimCamera::SimCamera(SimCameraConfig config, CameraModel camera)
    : config_(std::move(config)), camera_(std::move(camera)) {
  info_.backend = "sim";
  info_.id = camera_.name;
  info_.model = fmt::format("simulated {} camera", SceneKindName(config_.scene.kind));
  info_.vendor = "swimcap";
  info_.serial = camera_.name;
  info_.formats = SimFormats(camera_);
}

SimCamera::~SimCamera() {
  (void)Stop();
  Close();
}

Result<std::unique_ptr<SimCamera>> SimCamera::Create(SimCameraConfig config) {
  const CameraModel* model = config.rig.Find(config.camera_name);
  if (model == nullptr) return MakeError(ErrorCode::kNotFound, "sim camera '{}': not in the rig", config.camera_name);
  auto motion = MakeMotion(config.motion, *config.rig.volume, config.motion_offset);
  if (!motion) return motion.error().Context(fmt::format("sim camera '{}'", config.camera_name));
  CameraModel camera = *model;
  std::unique_ptr<SimCamera> out(new SimCamera(std::move(config), std::move(camera)));
  out->world_ = std::make_unique<World>(out->config_.scene, std::move(*motion), *out->config_.rig.volume);
  return out;
}

Status SimCamera::Open(const Format& requested) {
  if (state_ != State::kClosed) return MakeError(ErrorCode::kState, "sim camera '{}': already open", camera_.name);
  if (requested.width != camera_.intrinsics.width || requested.height != camera_.intrinsics.height) {
    return MakeError(ErrorCode::kUnsupported, "sim camera '{}': {}x{} requested, the rig camera is {}x{}", camera_.name,
                     requested.width, requested.height, camera_.intrinsics.width, camera_.intrinsics.height);
  }
  if (requested.rate_num <= 0 || requested.rate_den <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "sim camera '{}': rate {}/{}", camera_.name, requested.rate_num,
                     requested.rate_den);
  }
  Format format = requested;
  if (format.field_order == FieldOrder::kUnknown) {
    format.field_order = SimFormats(camera_).front().field_order;
  }
  if (format.pixel_format == PixelFormat::kDv) format.field_order = FieldOrder::kBottomFirst;
  SWIMCAP_RETURN_IF_ERROR(config_.faults.Check(FramePeriod(format.rate_num, format.rate_den)));
  FrameRenderOptions options;
  options.pixel_format = format.pixel_format;
  options.field_order = format.field_order;
  options.noise_sigma = config_.noise_sigma;
  options.seed = config_.scene.seed;
  options.render.edge_samples = config_.edge_samples;
  auto renderer = FrameRenderer::Create(world_.get(), camera_, options);
  if (!renderer) return renderer.error();
  renderer_ = std::move(*renderer);
  format_ = format;
  cache_.reset();
  cache_built_ = false;
  if (config_.prerender_frames > 0) {
    const Duration period = FramePeriod(format.rate_num, format.rate_den);
    // The pictures of frame k depend on the world, the camera, the format and the clock's
    // phase and drift (they set scene time), and on nothing else.
    const std::string key = fmt::format("swimcap-sim-r1 {} {} format={} noise={:.6f} edges={} phase={} drift={:.9f}",
                                        world_->Key(), CameraKey(camera_), format.ToString(), config_.noise_sigma,
                                        config_.edge_samples, config_.faults.start_phase.count(),
                                        config_.faults.drift_ppm);
    const SimClock scene_clock(MonotonicTime::FromNs(0), period, config_.faults);
    auto cache = PrerenderCache::OpenOrBuild(
        config_.cache_dir, key, renderer_->PayloadBytes(), config_.prerender_frames,
        [&](std::int64_t k) -> Result<std::vector<std::uint8_t>> {
          auto frame = renderer_->Render(k, scene_clock.SceneTime(k), period / 2);
          if (!frame) return frame.error();
          return std::move(frame->payload);
        },
        &cache_built_);
    if (!cache) return cache.error().Context(fmt::format("sim camera '{}'", camera_.name));
    cache_ = std::move(*cache);
  }
  state_ = State::kOpened;
  return OkStatus();
}

Status SimCamera::Start(capture::FrameSink* sink) {
  if (state_ != State::kOpened) {
    return MakeError(ErrorCode::kState, "sim camera '{}': Start() needs an opened, stopped camera", camera_.name);
  }
  if (sink == nullptr) return MakeError(ErrorCode::kInvalidArgument, "sim camera '{}': no sink", camera_.name);
  const Duration period = FramePeriod(format_.rate_num, format_.rate_den);
  const MonotonicTime now = NowMonotonic();
  const MonotonicTime epoch = config_.epoch.value_or(now + Milliseconds(100));
  clock_.emplace(epoch, period, config_.faults);
  const std::int64_t first = clock_->FirstFrameAtOrAfter(now);
  {
    std::lock_guard lock(truth_mutex_);
    truth_.clear();
  }
  if (!config_.ground_truth_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(config_.ground_truth_dir, ec);
    const std::string base = config_.ground_truth_dir + "/" + camera_.name;
    const bool continues =
        SameWorldRecord(base, epoch.ns(), period.count(), config_.motion, config_.motion_offset.count());
    std::ofstream faults(base + ".faults.json");
    nlohmann::json j = config_.faults.ToJson();
    j["camera"] = camera_.name;
    j["epoch_ns"] = epoch.ns();
    j["motion"] = config_.motion;
    j["motion_offset_ns"] = config_.motion_offset.count();
    j["period_ns"] = period.count();
    j["first_frame_index"] = first;
    faults << j.dump(2) << "\n";
    truth_csv_.open(base + ".truth.csv", continues ? std::ios::app : std::ios::trunc);
    if (!faults || !truth_csv_) {
      return MakeError(ErrorCode::kIo, "sim camera '{}': cannot write ground truth in {}", camera_.name,
                       config_.ground_truth_dir);
    }
    if (!continues) truth_csv_ << kTruthHeader << "\n";
  }
  delivered_ = 0;
  dropped_ = 0;
  stop_ = false;
  state_ = State::kStreaming;
  thread_ = std::thread([this, sink, first] { Run(sink, first); });
  return OkStatus();
}

Status SimCamera::SetEpoch(MonotonicTime epoch) {
  if (state_ == State::kStreaming) {
    return MakeError(ErrorCode::kState, "sim camera '{}': cannot move the epoch while streaming", camera_.name);
  }
  config_.epoch = epoch;
  return OkStatus();
}

Status SimCamera::Stop() {
  if (state_ != State::kStreaming) return OkStatus();
  if (std::this_thread::get_id() == thread_.get_id()) {
    return MakeError(ErrorCode::kState, "sim camera '{}': Stop() called from its own grab thread (a sink callback)",
                     camera_.name);
  }
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (truth_csv_.is_open()) truth_csv_.close();
  state_ = State::kOpened;
  return OkStatus();
}

void SimCamera::Close() {
  if (state_ == State::kStreaming) (void)Stop();
  renderer_.reset();
  cache_.reset();
  state_ = State::kClosed;
}

capture::CameraStats SimCamera::stats() const {
  capture::CameraStats s;
  s.frames_delivered = delivered_.load();
  s.frames_dropped_device = dropped_.load();
  return s;
}

std::vector<FrameTruth> SimCamera::Truth() const {
  std::lock_guard lock(truth_mutex_);
  return truth_;
}

void SimCamera::Record(const FrameTruth& t) {
  std::lock_guard lock(truth_mutex_);
  truth_.push_back(t);
  if (truth_csv_.is_open()) {
    truth_csv_ << fmt::format("{},{},{},{},{},{},{},{},{}\n", t.index, t.sequence, t.delivered ? 1 : 0,
                              t.true_capture.ns(), t.true_second_field.ns(), t.scene_time.count(), t.device_time.ns(),
                              t.delivered ? t.true_delivery.ns() : 0, t.delivered ? t.host_time.ns() : 0);
    truth_csv_.flush();
  }
}

Result<std::vector<std::uint8_t>> SimCamera::Payload(std::int64_t k) {
  if (cache_ && k < cache_->frame_count()) {
    std::vector<std::uint8_t> out;
    SWIMCAP_RETURN_IF_ERROR(cache_->Read(k, &out));
    return out;
  }
  const Duration period = clock_->period();
  auto frame = renderer_->Render(k, clock_->SceneTime(k), period / 2);
  if (!frame) return frame.error();
  return std::move(frame->payload);
}

void SimCamera::Run(capture::FrameSink* sink, std::int64_t first) {
  const SimClock& clock = *clock_;
  const bool interlaced = format_.field_order == FieldOrder::kBottomFirst || format_.field_order == FieldOrder::kTopFirst;
  std::int64_t last_sequence = -1;
  MonotonicTime last_delivery = MonotonicTime::FromNs(0);
  bool stalled = false;
  for (std::int64_t k = first; !stop_.load(std::memory_order_relaxed); ++k) {
    FrameTruth truth;
    truth.index = k;
    truth.sequence = static_cast<std::uint64_t>(k - first);
    truth.true_capture = clock.TrueCapture(k);
    truth.true_second_field = interlaced ? truth.true_capture + clock.period() / 2 : truth.true_capture;
    truth.scene_time = clock.SceneTime(k);
    truth.device_time = clock.DeviceTimestamp(k);
    if (clock.Disconnected(k)) {
      SleepUntil(truth.true_capture, stop_);
      sink->OnEvent({capture::CameraEventType::kDisconnected,
                     fmt::format("sim camera '{}': injected disconnect at frame {}", camera_.name, k), NowMonotonic()});
      return;
    }
    if (clock.Lost(k)) {
      if (clock.InStall(k) && !stalled) {
        stalled = true;
        SleepUntil(truth.true_capture, stop_);
        sink->OnEvent({capture::CameraEventType::kStalled,
                       fmt::format("sim camera '{}': injected stall from frame {}", camera_.name, k), NowMonotonic()});
      }
      Record(truth);
      continue;
    }
    auto payload = Payload(k);
    if (!payload) {
      sink->OnEvent({capture::CameraEventType::kError, payload.error().message, NowMonotonic()});
      return;
    }
    const MonotonicTime scheduled = std::max(clock.TrueDelivery(k), last_delivery);
    SleepUntil(scheduled, stop_);
    if (stop_.load(std::memory_order_relaxed)) return;
    if (stalled) {
      stalled = false;
      sink->OnEvent({capture::CameraEventType::kRecovered,
                     fmt::format("sim camera '{}': stream resumed at frame {}", camera_.name, k), NowMonotonic()});
    }
    // The earliest point the frame is seen: now (>= scheduled; later if rendering lagged).
    const MonotonicTime delivered = std::max(NowMonotonic(), scheduled);
    last_delivery = delivered;
    capture::Frame frame;
    frame.format = format_;
    frame.metadata.sequence = truth.sequence;
    frame.metadata.device_time = truth.device_time;
    frame.metadata.host_time = clock.Perceived(delivered);
    frame.metadata.field_order = format_.field_order;
    const auto gap = static_cast<std::int64_t>(truth.sequence) - last_sequence - 1;
    if (gap > 0) {
      frame.metadata.flags |= capture::kFrameDroppedBefore;
      frame.metadata.dropped_before = static_cast<std::uint32_t>(gap);
      dropped_ += static_cast<std::uint64_t>(gap);
    }
    last_sequence = static_cast<std::int64_t>(truth.sequence);
    frame.data = std::move(*payload);
    truth.delivered = true;
    truth.true_delivery = delivered;
    truth.host_time = frame.metadata.host_time;
    Record(truth);
    ++delivered_;
    sink->OnFrame(std::move(frame));
  }
}

Result<std::vector<capture::DeviceInfo>> SimBackend::Enumerate(const capture::DeviceOptions& options) {
  SWIMCAP_ASSIGN_OR_RETURN(const Rig rig, LoadRig(options));
  std::vector<capture::DeviceInfo> out;
  for (const auto& camera : rig.cameras) {
    capture::DeviceInfo info;
    info.backend = "sim";
    info.id = camera.name;
    info.model = "simulated camera";
    info.vendor = "swimcap";
    info.serial = camera.name;
    info.formats = SimFormats(camera);
    out.push_back(std::move(info));
  }
  return out;
}

Result<std::unique_ptr<capture::Camera>> SimBackend::Create(const std::string& device_id,
                                                            const capture::DeviceOptions& options) {
  SWIMCAP_ASSIGN_OR_RETURN(SimCameraConfig config, SimCameraConfig::FromOptions(device_id, options));
  SWIMCAP_ASSIGN_OR_RETURN(auto camera, SimCamera::Create(std::move(config)));
  return std::unique_ptr<capture::Camera>(std::move(camera));
}

}  // namespace swimcap::sim

// The "sim" camera backend: cameras of a virtual rig filming the simulated world, on the
// clock model of sim_clock.h, through the ordinary capture interface (capture/camera.h).
//
// DeviceOptions (all optional; unknown keys are rejected by name):
//   rig          rig file path, or a built-in layout "pool6" (default) / "gaitlab8"
//   scene        pool | lab | calibration | control-points (default: pool, or lab when the
//                rig's volume lies above z = 0)
//   motion       see MotionNames() (default "ball")
//   motion_offset_ns  the motion runs this far ahead of scene time (negative: behind;
//                default 0): where along its lane the swimmer is when a take starts
//   infrared     0/1, lab: grayscale IR look
//   seed         world and fault seed
//   noise_sigma  sensor noise in 8-bit levels (default 1)
//   edge_samples anti-aliasing samples per axis at edges (default 4)
//   epoch_ns     CLOCK_MONOTONIC ns of scene time 0; share it between cameras so they film
//                the same world (default: Start() + 100 ms)
//   cache_dir, prerender_frames   pre-render frames [0, n) at Open() into the cache
//   ground_truth_dir              write <camera>.truth.csv and <camera>.faults.json
//   and the fault keys of ClockFaults::OptionKeys().
// Device ids are the rig's camera names.
#pragma once

#include <atomic>
#include <cstdint>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/camera.h"
#include "capture/sim/frame_renderer.h"
#include "capture/sim/prerender_cache.h"
#include "capture/sim/sim_clock.h"
#include "capture/sim/world.h"
#include "common/camera.h"

namespace swimcap::sim {

/// What really happened to one frame index (the camera's ground truth).
struct FrameTruth {
  std::int64_t index = 0;          ///< frame index since the world epoch
  std::uint64_t sequence = 0;      ///< device sequence (index - first index)
  bool delivered = false;          ///< false: lost (drop or stall)
  MonotonicTime true_capture;      ///< first field, true host clock
  MonotonicTime true_second_field; ///< second field (== true_capture if progressive)
  Duration scene_time{0};          ///< first field's scene time
  DeviceTime device_time;
  MonotonicTime true_delivery;     ///< when the frame was handed to the sink (true clock)
  MonotonicTime host_time;         ///< what the frame said (perceived node clock)
};

struct SimCameraConfig {
  Rig rig;
  std::string camera_name;
  SceneOptions scene;
  std::string motion = "ball";
  Duration motion_offset{0};  ///< see MakeMotion's time_offset
  double noise_sigma = 1.0;
  int edge_samples = 4;
  std::optional<MonotonicTime> epoch;
  std::string cache_dir;
  std::int64_t prerender_frames = 0;
  std::string ground_truth_dir;
  ClockFaults faults;

  static Result<SimCameraConfig> FromOptions(const std::string& device_id, const capture::DeviceOptions& options);
};

class SimCamera final : public capture::Camera {
 public:
  static Result<std::unique_ptr<SimCamera>> Create(SimCameraConfig config);
  ~SimCamera() override;

  const capture::DeviceInfo& info() const override { return info_; }
  Status Open(const capture::Format& format) override;
  Status Start(capture::FrameSink* sink) override;
  Status Stop() override;
  void Close() override;
  capture::CameraStats stats() const override;
  capture::Format format() const override { return format_; }

  /// Sets the world epoch (scene time 0) for the next Start(): cameras of one session
  /// share it to film the same world. Not while streaming.
  Status SetEpoch(MonotonicTime epoch);
  /// Ground truth of every frame index from the first to the last streamed (thread-safe).
  std::vector<FrameTruth> Truth() const;
  /// The clock of the current/last stream (valid after Start()).
  const SimClock* clock() const { return clock_ ? &*clock_ : nullptr; }
  const CameraModel& camera_model() const { return camera_; }
  /// True iff Open() found or built the pre-render cache (and whether it had to render).
  bool cached() const { return cache_ != nullptr; }
  bool cache_built() const { return cache_built_; }

 private:
  enum class State { kClosed, kOpened, kStreaming };
  explicit SimCamera(SimCameraConfig config, CameraModel camera);
  void Run(capture::FrameSink* sink, std::int64_t first);
  Result<std::vector<std::uint8_t>> Payload(std::int64_t k);
  void Record(const FrameTruth& truth);

  SimCameraConfig config_;
  CameraModel camera_;
  capture::DeviceInfo info_;
  capture::Format format_;
  State state_ = State::kClosed;
  std::unique_ptr<World> world_;
  std::unique_ptr<FrameRenderer> renderer_;
  std::unique_ptr<PrerenderCache> cache_;
  bool cache_built_ = false;
  std::optional<SimClock> clock_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> delivered_{0};
  std::atomic<std::uint64_t> dropped_{0};
  mutable std::mutex truth_mutex_;
  std::vector<FrameTruth> truth_;
  std::ofstream truth_csv_;
};

class SimBackend final : public capture::CameraBackend {
 public:
  std::string name() const override { return "sim"; }
  Result<std::vector<capture::DeviceInfo>> Enumerate(const capture::DeviceOptions& options) override;
  Result<std::unique_ptr<capture::Camera>> Create(const std::string& device_id,
                                                  const capture::DeviceOptions& options) override;
};

/// Formats a sim camera of this model offers (rig size; DV only at 720x576).
std::vector<capture::Format> SimFormats(const CameraModel& camera);

}  // namespace swimcap::sim

// Time alignment of a take's cameras (DESIGN.md, Processor step 1).
//
// Every camera's frames.csv gives each kept frame a node-local capture time (host_ns,
// CLOCK_MONOTONIC of the node) and the session time the recorder mapped it to online.
// With the node's clock-sync samples the mapping is refitted over the whole take
// (clock::FitOffline), which is better than the online estimate; without samples the
// recorded session_ns are used as they are. Interlaced cameras have two fields per frame:
// the first (bottom for PAL DV) at the frame's time, the second half a frame later.
//
// Frame sets: on a regular grid of output instants (every field_interval, 20 ms for PAL,
// from the latest first field to the earliest last field over all cameras) each camera
// contributes its nearest field; the residual (field time - instant) says how far off it
// is. Free-running cameras have a constant phase against the grid plus slow drift; a
// dropped frame shows as a residual of about one field interval.
//
// Frame clock: a free-running camera delivers frames at a constant period, but what the host
// stamps on them is late by a varying amount (scheduling, USB/FireWire transfer, a sim
// camera's wake-up) and never early. So each camera's frame times are fitted with a line
// over the device sequence that lies below every timestamp and minimizes the total delay
// above it (the lower convex hull's edge over the mean sequence: an exact linear program),
// and every frame takes its time from the line. A constant latency that every timestamp
// carries (the end-of-frame stamp of V4L2/DV, a converter's delay) stays: subtract it
// with `timestamp_delay` (all cameras) or CameraTimeline::delay (one camera).
//
// Refinement: a constant per-camera delay the timestamps cannot see (e.g. a DV
// converter's latency) is estimated by cross-correlating a motion signal (silhouette area
// or frame-difference energy) against a reference camera, with parabolic interpolation of
// the correlation peak for a fraction of a field.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "capture/recording/sidecar/frames_csv.h"
#include "common/clock/clock_sync.h"
#include "common/time.h"

namespace swimcap::processing::timing {

struct TimingOptions {
  /// Output instants: one every field_interval (20 ms = PAL fields; 40 ms = PAL frames).
  Duration field_interval = Milliseconds(20);
  /// A camera's contribution to a frame set is marked missing (frame -1) when its nearest
  /// field is further than this from the instant (default: one field interval, i.e. only
  /// after a drop).
  Duration max_residual = Milliseconds(20);
  /// Refit node clocks from clock-sync samples when a node has them.
  bool refit_clocks = true;
  /// Fit each camera's frame times with its frame clock (the lower envelope above); off:
  /// every frame keeps its own timestamp.
  bool fit_frame_clock = true;
  /// Time from the start of a frame (its first field) to its timestamp, subtracted from
  /// every camera's times: 0 when the timestamp marks the frame's start; about one frame
  /// period plus the transfer latency for timestamps taken when the frame has arrived
  /// (DV over FireWire, V4L2 end-of-frame stamps, the sim camera: 40 + 2 ms).
  Duration timestamp_delay{0};
  clock::EstimatorOptions estimator;
  /// Throws OptionsError naming the option.
  void Check() const;
};

/// One camera's recording as timing sees it.
struct CameraTimeline {
  std::string name;
  /// Interlaced (two fields per frame, the second frame_period/2 after the first).
  bool interlaced = true;
  /// Nominal frame period (40 ms for PAL).
  Duration frame_period = Milliseconds(40);
  std::vector<capture::recording::FrameRecord> frames;
  /// Where in `frames` the camera was reopened (a node restarted during the take: its part
  /// folders, take_parts.h): the frame clock is fitted per part. Empty: one part.
  std::vector<std::size_t> part_begin;
  /// The node's clock-sync exchanges (empty: use session_ns as recorded).
  std::vector<clock::SyncSample> clock_samples;
  /// Constant delay to subtract from every time (refinement result; 0 = none).
  Duration delay{0};
};

/// A field of a camera: frame = media index from frames.csv, field 0 = first in time.
struct FieldRef {
  std::int64_t frame = -1;     ///< -1: missing in this set
  int field = 0;               ///< 0 first field, 1 second field (always 0 progressive)
  Duration residual{0};        ///< field time - instant
};

struct FrameSet {
  std::int64_t index = 0;
  SessionTime instant;
  std::vector<FieldRef> cameras;  ///< in the order of the timelines given
};

struct CameraTimingReport {
  std::string name;
  std::string clock;             ///< "refit: <mapping>" or "as recorded"
  std::int64_t fields = 0;       ///< fields in the take (kept frames x fields per frame)
  std::int64_t dropped_frames = 0;  ///< device drops + queue drops + damaged, from frames.csv
  Duration phase{0};             ///< median residual over the frame sets it fills
  Duration mean_abs_residual{0};
  Duration max_abs_residual{0};
  std::int64_t missing_sets = 0;     ///< frame sets without a field of this camera
  std::int64_t displaced_sets = 0;   ///< sets where |residual| > field_interval/2 (drops)
  /// Frame clock fit: how late the timestamps were above the fitted line (mean, max);
  /// 0 and frame_clock_fit false when the fit was off or not possible.
  bool frame_clock_fit = false;
  Duration timestamp_late_mean{0};
  Duration timestamp_late_max{0};
};

struct TimingResult {
  std::vector<FrameSet> sets;
  std::vector<CameraTimingReport> cameras;
};

/// Session time of each field of each kept frame (after the clock refit and delay), in
/// media order: (frame index, field, time). Throws InputError for a frame without a usable
/// time.
struct FieldTime {
  std::int64_t frame = 0;
  int field = 0;
  SessionTime time;
};
/// The frame clock fit of one camera (see above).
struct FrameClockFit {
  bool fitted = false;
  double period_ns = 0;        ///< the fitted line's slope: session ns per device sequence step
  Duration late_mean{0};       ///< mean of timestamp - line over the frames
  Duration late_max{0};
  std::string why_not;         ///< when not fitted and the option was on
};
std::vector<FieldTime> FieldTimes(const CameraTimeline& camera, const TimingOptions& options,
                                  std::string* clock_description = nullptr, FrameClockFit* fit = nullptr);

/// Every camera of a take: `folder` is a node folder (manifest.json) or a take folder whose
/// subfolders are node folders (sorted by name). Frames from each camera's frames.csv,
/// interlacing and frame period from the manifest format, the node's clock samples from
/// clock.samples_file or else clock_samples.csv beside the manifest (none: recorded
/// session times are used). Throws InputError naming the file and field.
std::vector<CameraTimeline> ReadTakeTimelines(const std::string& folder);

/// Builds the frame sets. Throws InputError (camera named) when a camera has no frame
/// or the cameras do not overlap in time.
TimingResult BuildFrameSets(const std::vector<CameraTimeline>& cameras, const TimingOptions& options);

/// CSV: "set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns,..." one line per set.
std::string FrameSetsCsv(const std::vector<CameraTimeline>& cameras, const TimingResult& result);
/// Human-readable report table (one line per camera).
std::string FormatReport(const TimingResult& result);

/// Parses a node's clock_samples.csv (client/clocksync format: sequence,burst,t1_local_ns,
/// t2_session_ns,t3_session_ns,t4_local_ns,rtt_ns,offset_ns,burst_best). Throws
/// InputError with file and line.
std::vector<clock::SyncSample> ParseClockSamplesCsv(const std::string& text, const std::string& source);

/// Delay of `signal` against `reference`, both sampled every `interval` on the same
/// instants: the lag (in ns) maximizing their normalized cross-correlation within
/// +-max_lag, refined by a parabola through the peak and its neighbours. Positive: the
/// camera's timestamps are late by that much (its picture at t shows the world at
/// t - delay). NaN samples (missing fields) are skipped. Throws std::invalid_argument if
/// the signals are too short or flat.
Duration EstimateDelay(const std::vector<double>& reference, const std::vector<double>& signal,
                       Duration interval, Duration max_lag);

}  // namespace swimcap::processing::timing

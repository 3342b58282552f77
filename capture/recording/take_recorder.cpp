#include "capture/recording/take_recorder.h"

#include <cerrno>
#include <filesystem>
#include <system_error>

#include <spdlog/spdlog.h>

#include "capture/recording/disk_space.h"

#ifndef SWIMCAP_VERSION
#define SWIMCAP_VERSION "unknown"
#endif

namespace swimcap::capture::recording {

namespace fs = std::filesystem;

Status CheckFolderName(const std::string& what, const std::string& name) {
  if (name.empty() || name.size() > 128 || name == "." || name == "..") {
    return MakeError(ErrorCode::kInvalidArgument, "{} name '{}' must be 1-128 characters", what, name);
  }
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                    c == '_' || c == '.';
    if (!ok) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{} name '{}' may only contain letters, digits, '-', '_' and '.'", what, name);
    }
  }
  return OkStatus();
}

Status TakeOptions::Check() const {
  if (output_root.empty()) return MakeError(ErrorCode::kInvalidArgument, "output_root is not set");
  SWIMCAP_RETURN_IF_ERROR(CheckFolderName("take", take));
  SWIMCAP_RETURN_IF_ERROR(CheckFolderName("node", node));
  return OkStatus();
}

TakeRecorder::TakeRecorder(TakeOptions options, std::vector<TakeCamera> cameras, const ClockMapping* clock)
    : options_(std::move(options)), cameras_(std::move(cameras)), clock_(clock) {}

TakeRecorder::~TakeRecorder() {
  if (state_ != State::kIdle && state_ != State::kFinished) {
    auto r = Finish();
    if (!r) spdlog::error("take {}: {}", options_.take, r.error().ToString());
  }
}

Status TakeRecorder::Expect(State state, const char* command) const {
  if (state_ == state) return OkStatus();
  static const char* kNames[] = {"idle", "armed", "recording", "stopping", "finished"};
  return MakeError(ErrorCode::kState, "take {}: {} is not allowed while {}", options_.take, command,
                   kNames[static_cast<int>(state_)]);
}

Manifest TakeRecorder::BuildManifest(const char* state, const std::vector<CameraRecordingSummary>* summaries) const {
  Manifest m;
  m.take = options_.take;
  m.node = options_.node;
  m.state = state;
  m.software_version = SWIMCAP_VERSION;
  m.created_utc = created_utc_;
  m.start_session_ns = t0_.ns();
  m.stop_session_ns = t1_.ns();
  m.clock = clock_->Describe();
  for (std::size_t i = 0; i < cameras_.size(); ++i) {
    const TakeCamera& tc = cameras_[i];
    const Format f = tc.camera->format();
    const DeviceInfo& info = tc.camera->info();
    ManifestCamera c;
    c.name = tc.name;
    c.backend = info.backend;
    c.device_id = info.id;
    c.model = info.model;
    c.vendor = info.vendor;
    c.serial = info.serial;
    c.format = {PixelFormatName(f.pixel_format), f.width, f.height, f.rate_num, f.rate_den,
                FieldOrderName(f.field_order)};
    const VideoCodec codec = i < recorders_.size() ? recorders_[i]->codec()
                                                   : CodecFor(f, tc.options.media.codec).ValueOr(tc.options.media.codec);
    c.container = codec == VideoCodec::kDv ? "dv" : "matroska";
    c.codec = VideoCodecName(codec);
    c.frames_csv = tc.name + ".frames.csv";
    c.first_session_ns = kInvalidTimeNs;
    c.last_session_ns = kInvalidTimeNs;
    c.status = "recording";
    if (summaries) {
      const CameraRecordingSummary& s = (*summaries)[i];
      c.files = s.files;
      c.frames_written = s.frames_written;
      c.drops = s.drops;
      c.first_session_ns = s.first_session_ns;
      c.last_session_ns = s.last_session_ns;
      c.status = s.failed || !s.error.empty() ? "error" : "ok";
      c.error = s.error;
    } else {
      const bool split = tc.options.split_every > Duration(0) || tc.options.split_bytes > 0;
      c.files = {tc.name + (split ? ".000" : "") + MediaExtension(codec)};
    }
    m.cameras.push_back(std::move(c));
  }
  return m;
}

Status TakeRecorder::Arm() {
  SWIMCAP_RETURN_IF_ERROR(Expect(State::kIdle, "arm"));
  SWIMCAP_RETURN_IF_ERROR(options_.Check());
  if (cameras_.empty()) return MakeError(ErrorCode::kInvalidArgument, "take {}: no cameras", options_.take);
  std::uint64_t rate = 0;
  for (std::size_t i = 0; i < cameras_.size(); ++i) {
    TakeCamera& tc = cameras_[i];
    if (!tc.camera) return MakeError(ErrorCode::kInternal, "take camera {} has no camera", tc.name);
    for (std::size_t j = 0; j < i; ++j) {
      if (cameras_[j].name == tc.name) {
        return MakeError(ErrorCode::kInvalidArgument, "two cameras are named '{}'", tc.name);
      }
    }
    const Format f = tc.camera->format();
    SWIMCAP_ASSIGN_OR_RETURN(VideoCodec codec, CodecFor(f, tc.options.media.codec));
    rate += EstimateBytesPerSecond(f, codec);
  }

  folder_ = options_.output_root + "/" + options_.take + "/" + options_.node;
  std::error_code ec;
  fs::create_directories(options_.output_root + "/" + options_.take, ec);
  if (ec) return MakeError(ErrorCode::kIo, "{}/{}: cannot create take folder: {}", options_.output_root, options_.take, ec.message());
  if (!fs::create_directory(folder_, ec)) {
    if (ec) return MakeError(ErrorCode::kIo, "{}: cannot create: {}", folder_, ec.message());
    return MakeError(ErrorCode::kAlreadyExists, "{}: take folder already exists; choose another take name", folder_);
  }
  const double seconds = options_.expected_seconds > 0 ? options_.expected_seconds : 60.0;
  if (Status st = CheckDiskSpace(folder_, rate, seconds, options_.reserve_bytes); !st) {
    std::error_code ignored;
    fs::remove(folder_, ignored);
    return st.error().Context(fmt::format("take {} not started", options_.take));
  }
  created_utc_ = FormatIso8601(NowRealtime());
  SWIMCAP_RETURN_IF_ERROR(WriteManifest(folder_ + "/manifest.json", BuildManifest("recording", nullptr)));

  for (TakeCamera& tc : cameras_) {
    CameraRecorderOptions opts = tc.options;
    opts.name = tc.name;
    opts.directory = folder_;
    if (opts.low_space_bytes < options_.reserve_bytes / 2) opts.low_space_bytes = options_.reserve_bytes / 2;
    auto rec = std::make_unique<CameraRecorder>(tc.camera->format(), clock_, std::move(opts));
    SWIMCAP_RETURN_IF_ERROR(rec->Start(SessionTime::Invalid(), SessionTime::Invalid()));
    recorders_.push_back(std::move(rec));
  }
  state_ = State::kArmed;
  streaming_.assign(cameras_.size(), false);
  for (std::size_t i = 0; i < cameras_.size(); ++i) {
    if (Status st = cameras_[i].camera->Start(recorders_[i].get()); !st) {
      Error e = st.error().Context(fmt::format("camera {}", cameras_[i].name));
      auto finished = Finish();
      (void)finished;
      return e;
    }
    streaming_[i] = true;
  }
  return OkStatus();
}

Status TakeRecorder::Start(SessionTime t0) {
  SWIMCAP_RETURN_IF_ERROR(Expect(State::kArmed, "start"));
  if (!t0.valid()) return MakeError(ErrorCode::kInvalidArgument, "take {}: start time is not set", options_.take);
  t0_ = t0;
  for (auto& r : recorders_) r->SetStart(t0);
  state_ = State::kRecording;
  return OkStatus();
}

Status TakeRecorder::Stop(SessionTime t1) {
  SWIMCAP_RETURN_IF_ERROR(Expect(State::kRecording, "stop"));
  if (!t1.valid() || t1 <= t0_) {
    return MakeError(ErrorCode::kInvalidArgument, "take {}: stop time must be after the start time", options_.take);
  }
  t1_ = t1;
  for (auto& r : recorders_) r->SetStop(t1);
  state_ = State::kStopping;
  return OkStatus();
}

bool TakeRecorder::AllDone() const {
  for (const auto& r : recorders_) {
    if (!r->done()) return false;
  }
  return true;
}

Result<TakeResult> TakeRecorder::Finish() {
  if (state_ == State::kIdle || state_ == State::kFinished) {
    SWIMCAP_RETURN_IF_ERROR(Expect(State::kStopping, "finish"));
  }
  for (std::size_t i = 0; i < cameras_.size(); ++i) {
    if (i < streaming_.size() && streaming_[i]) {
      if (Status st = cameras_[i].camera->Stop(); !st) {
        spdlog::warn("take {}: stopping camera {}: {}", options_.take, cameras_[i].name, st.error().ToString());
      }
      streaming_[i] = false;
    }
  }
  TakeResult result;
  result.folder = folder_;
  bool failed = false;
  for (auto& r : recorders_) {
    r->EndOfStream();
    result.cameras.push_back(r->Finish());
    failed = failed || result.cameras.back().failed;
  }
  // Cameras whose recorder was never created (Arm failed half-way) get empty summaries.
  while (result.cameras.size() < cameras_.size()) {
    CameraRecordingSummary s;
    s.failed = true;
    s.error = "not started";
    result.cameras.push_back(s);
    failed = true;
  }
  state_ = State::kFinished;
  result.manifest = BuildManifest(failed ? "failed" : "stopped", &result.cameras);
  if (Status st = WriteManifest(folder_ + "/manifest.json", result.manifest); !st) {
    return st.error().Context(fmt::format("take {}: final manifest (the start manifest and frames.csv stay valid)",
                                          options_.take));
  }
  return result;
}

}  // namespace swimcap::capture::recording

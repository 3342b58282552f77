#include "capture/recording/take_recorder.h"

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <system_error>

#include <spdlog/spdlog.h>

#include "capture/recording/disk_space.h"
#include "capture/recording/sidecar/frames_csv.h"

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

namespace {

/// "part7" -> 7; 0 for anything else.
int PartNumber(const std::string& name) {
  if (name.size() < 5 || name.compare(0, 4, "part") != 0 || name.size() > 12) return 0;
  int n = 0;
  for (std::size_t i = 4; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return 0;
    n = n * 10 + (name[i] - '0');
  }
  return n >= 2 ? n : 0;
}

}  // namespace

std::vector<TakePart> ListTakeParts(const std::string& node_folder) {
  std::vector<TakePart> parts;
  auto add = [&](const std::string& folder, int number) {
    auto m = ReadManifest(folder + "/manifest.json");
    if (!m) return;
    TakePart p;
    p.folder = folder;
    p.number = number;
    p.manifest = std::move(*m);
    parts.push_back(std::move(p));
  };
  add(node_folder, 1);
  std::vector<int> numbers;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(node_folder, ec)) {
    const int n = PartNumber(entry.path().filename().string());
    if (n > 0 && entry.is_directory(ec)) numbers.push_back(n);
  }
  std::sort(numbers.begin(), numbers.end());
  for (int n : numbers) add(fmt::format("{}/part{}", node_folder, n), n);
  return parts;
}

Result<bool> CloseInterruptedPart(const std::string& folder, const std::string& why) {
  const std::string path = folder + "/manifest.json";
  SWIMCAP_ASSIGN_OR_RETURN(Manifest m, ReadManifest(path));
  if (m.state != "recording") return false;
  for (ManifestCamera& c : m.cameras) {
    c.frames_written = 0;
    c.drops = {};
    c.first_session_ns = kInvalidTimeNs;
    c.last_session_ns = kInvalidTimeNs;
    c.status = "error";
    c.error = why;
    // Only committed lines count: the media file holds at least those frames.
    auto csv = ReadFramesCsv(folder + "/" + c.frames_csv);
    if (!csv) {
      c.error += "; " + csv.error().message;
    } else {
      for (const FrameRecord& r : csv->records) {
        switch (r.status) {
          case FrameStatus::kWritten:
          case FrameStatus::kDamaged:
            c.frames_written++;
            if (r.status == FrameStatus::kDamaged) c.drops.damaged++;
            if (r.session_ns != kInvalidTimeNs) {
              if (c.first_session_ns == kInvalidTimeNs) c.first_session_ns = r.session_ns;
              c.last_session_ns = r.session_ns;
            }
            break;
          case FrameStatus::kDroppedDevice: c.drops.device += r.count; break;
          case FrameStatus::kDroppedQueueFull: c.drops.queue_full += r.count; break;
        }
      }
    }
    // The files that are there: the start manifest names the first; split files follow it.
    std::vector<std::string> files;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(folder, ec)) {
      const std::string f = entry.path().filename().string();
      const bool media = f.size() > 4 && (f.ends_with(".mkv") || f.ends_with(".dv"));
      if (media && f.compare(0, c.name.size() + 1, c.name + ".") == 0 && entry.is_regular_file(ec)) files.push_back(f);
    }
    std::sort(files.begin(), files.end());
    c.files = files;
  }
  m.state = "failed";
  SWIMCAP_RETURN_IF_ERROR(WriteManifest(path, m));
  return true;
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

  node_folder_ = options_.output_root + "/" + options_.take + "/" + options_.node;
  folder_ = node_folder_;
  std::error_code ec;
  fs::create_directories(options_.output_root + "/" + options_.take, ec);
  if (ec) return MakeError(ErrorCode::kIo, "{}/{}: cannot create take folder: {}", options_.output_root, options_.take, ec.message());
  if (!fs::create_directory(folder_, ec)) {
    if (ec) return MakeError(ErrorCode::kIo, "{}: cannot create: {}", folder_, ec.message());
    if (!options_.continue_in_parts) {
      return MakeError(ErrorCode::kAlreadyExists, "{}: take folder already exists; choose another take name", folder_);
    }
    // An earlier process of this node recorded this take: close what it left, go on in a new part.
    int n = 2;
    while (fs::exists(fmt::format("{}/part{}", node_folder_, n), ec)) ++n;
    const std::string why =
        fmt::format("interrupted: the node process ended during the take; the take continues in part{}", n);
    for (const TakePart& p : ListTakeParts(node_folder_)) {
      auto closed = CloseInterruptedPart(p.folder, why);
      if (!closed) spdlog::warn("take {}: {}", options_.take, closed.error().ToString());
      const bool now = closed && *closed;
      auto reread = now ? ReadManifest(p.folder + "/manifest.json") : Result<Manifest>(p.manifest);
      TakePart part = p;
      part.closed_now = now;
      if (reread) part.manifest = std::move(*reread);
      earlier_parts_.push_back(std::move(part));
    }
    folder_ = fmt::format("{}/part{}", node_folder_, n);
    if (!fs::create_directory(folder_, ec)) {
      return MakeError(ErrorCode::kIo, "{}: cannot create: {}", folder_, ec ? ec.message() : "exists");
    }
    part_ = n;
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
      // The take ends here: its manifest says it failed and why (the recorders that kept no
      // frame removed their empty media files).
      if (auto finished = Finish(); finished) {
        Manifest m = finished->manifest;
        m.state = "failed";
        ManifestCamera& c = m.cameras[i];
        c.status = "error";
        c.error = c.error.empty() ? "arm failed: " + e.message : "arm failed: " + e.message + "; " + c.error;
        if (Status w = WriteManifest(folder_ + "/manifest.json", m); !w) spdlog::warn("{}", w.error().ToString());
      }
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

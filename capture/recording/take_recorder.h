// TakeRecorder: one take on one node — the folder <output_root>/<take>/<node>/, one
// CameraRecorder per camera, and manifest.json.
//
// State machine (every call checks it):
//   Idle --Arm()--> Armed --Start(T0)--> Recording --Stop(T1)--> Stopping --Finish()--> Finished
// Arm creates the folder and files, checks disk space, writes the manifest (state
// "recording") and starts the cameras streaming into their recorders; nothing is kept
// until T0. Frames are kept while T0 <= session time < T1. Finish stops the cameras,
// closes every file and rewrites the manifest atomically ("stopped", or "failed" if any
// camera's recording failed).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/camera.h"
#include "capture/recording/camera_recorder.h"
#include "capture/recording/clock_mapping.h"
#include "capture/recording/sidecar/manifest.h"

namespace swimcap::capture::recording {

struct TakeCamera {
  std::string name;  ///< config name, used for file names
  Camera* camera = nullptr;  ///< opened (Open(format) done); not owned
  CameraRecorderOptions options;  ///< name and directory are filled in by the TakeRecorder
};

struct TakeOptions {
  std::string output_root;
  std::string take;  ///< folder name: letters, digits, '-', '_', '.'
  std::string node;  ///< folder name, same rule
  /// Expected length for the disk-space check; <= 0 means open-ended (checks 60 s).
  double expected_seconds = 0;
  std::uint64_t reserve_bytes = 64ull << 20;  ///< free space that must remain (also the low-space stop)

  Status Check() const;
};

struct TakeResult {
  Manifest manifest;
  std::string folder;
  std::vector<CameraRecordingSummary> cameras;  ///< in TakeCamera order
};

/// Folder-name rule shared by take and node names.
Status CheckFolderName(const std::string& what, const std::string& name);

class TakeRecorder {
 public:
  TakeRecorder(TakeOptions options, std::vector<TakeCamera> cameras, const ClockMapping* clock);
  ~TakeRecorder();
  TakeRecorder(const TakeRecorder&) = delete;
  TakeRecorder& operator=(const TakeRecorder&) = delete;

  Status Arm();
  Status Start(SessionTime t0);
  Status Stop(SessionTime t1);
  /// True when every camera's recorder is done (passed T1, failed or ended).
  bool AllDone() const;
  /// Stops the cameras, closes the files, writes the final manifest.
  Result<TakeResult> Finish();

  const std::string& folder() const { return folder_; }

 private:
  enum class State { kIdle, kArmed, kRecording, kStopping, kFinished };
  Status Expect(State state, const char* command) const;
  Manifest BuildManifest(const char* state, const std::vector<CameraRecordingSummary>* summaries) const;

  TakeOptions options_;
  std::vector<TakeCamera> cameras_;
  const ClockMapping* clock_;
  std::vector<std::unique_ptr<CameraRecorder>> recorders_;
  std::vector<bool> streaming_;
  std::string folder_;
  std::string created_utc_;
  SessionTime t0_;
  SessionTime t1_;
  State state_ = State::kIdle;
};

}  // namespace swimcap::capture::recording

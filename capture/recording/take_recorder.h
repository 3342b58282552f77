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
//
// Parts (TakeOptions::continue_in_parts): a node process restarted during a take and armed
// again for the same take finds its node folder already there. Instead of refusing, Arm
// closes what the ended process left (every part whose manifest still says "recording":
// state "failed", each camera status "error" with an error starting "interrupted", counts,
// first/last session time and files from the committed frames.csv lines; the media files
// and frames.csv are left untouched) and records into the next free part folder
// <take>/<node>/part2, part3, ... with its own manifest.json, frames.csv and media files.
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
  /// An existing node folder is continued in a new part folder (see above) instead of being
  /// an error ("take folder already exists").
  bool continue_in_parts = false;

  Status Check() const;
};

struct TakeResult {
  Manifest manifest;
  std::string folder;
  std::vector<CameraRecordingSummary> cameras;  ///< in TakeCamera order
};

/// A part of a take recorded by an earlier process of this node (found by Arm).
struct TakePart {
  std::string folder;       ///< the part's folder (the node folder itself for part 1)
  int number = 1;           ///< 1 = the node folder, 2.. = partN
  bool closed_now = false;  ///< its manifest said "recording" and Arm closed it as interrupted
  Manifest manifest;        ///< as it is now on disk
};

/// The parts under an existing node folder (1 = the folder itself, then part2, part3, ...
/// in order), each with its manifest; parts without a readable manifest are skipped.
std::vector<TakePart> ListTakeParts(const std::string& node_folder);
/// Closes a part left by a process that ended during the take (manifest state
/// "recording"): counts from its committed frames.csv lines, state "failed", cameras
/// "error" with `why` (which should start with "interrupted"). Other states are left alone.
Result<bool> CloseInterruptedPart(const std::string& folder, const std::string& why);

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
  /// The node folder (<output_root>/<take>/<node>); folder() is a part folder inside it for part >= 2.
  const std::string& node_folder() const { return node_folder_; }
  /// 1 = recording in the node folder, N >= 2 = in <node folder>/partN.
  int part() const { return part_; }
  /// Parts an earlier process left (found by Arm with continue_in_parts), in order.
  const std::vector<TakePart>& earlier_parts() const { return earlier_parts_; }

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
  std::string node_folder_;
  int part_ = 1;
  std::vector<TakePart> earlier_parts_;
  std::string created_utc_;
  SessionTime t0_;
  SessionTime t1_;
  State state_ = State::kIdle;
};

}  // namespace swimcap::capture::recording

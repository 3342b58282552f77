// The deinterlace stage over a recording (docs/processing.md "deinterlace"): one camera's
// frames -> pictures of every field, each with its own time.
//
// Modes:
//   field-native  every field as its own half-height picture (frame rows 2r + offset,
//                 ExtractField), to be used with CameraModel::ForField (row scale 1/2,
//                 field offset): the true geometry of each field, nothing interpolated;
//   yadif, bwdif  bob through libavfilter (send_field): every field as a full-height
//                 picture at the field's instant;
//   weave         the frames as recorded (both fields woven, one picture per frame).
// Progressive cameras give one picture per frame in every mode.
//
// Output in <out_dir>/<camera>/:
//   field_NNNNNN.png  (interlaced cameras, field-native/yadif/bwdif) NNNNNN = 2 x media frame
//                     index + 0 for the first field in time, + 1 for the second
//   frame_NNNNNN.png  (weave, progressive cameras) NNNNNN = media frame index
//   fields.csv        picture,frame,field,parity,row_offset,width,height,session_ns
//                     (field 0/1 = first/second in time; parity top|bottom|frame; session_ns
//                     = the field's time as the timing stage computes it (timing::FieldTimes
//                     with `timing`: clock refit, frame clock fit, timestamp delay); empty
//                     when unknown, e.g. for plain video files)
// and, with a rig, <out_dir>/rig_top.yaml and rig_bottom.yaml: every rig camera as seen
// through that field (CameraModel::ForField).
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "capture/camera.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing::deinterlace {

enum class FieldMode : std::uint8_t { kFieldNative, kYadif, kBwdif, kWeave };
const char* FieldModeName(FieldMode mode);
/// "field-native", "yadif", "bwdif", "weave"; throws OptionsError("mode", ...).
FieldMode ParseFieldMode(const std::string& name);

struct DeinterlaceStageOptions {
  /// A recorded take's node folder (manifest.json) or a video file (.dv, .mkv, ...).
  std::string input;
  /// Cameras of a node folder (empty: every camera of the manifest). For a video file: at
  /// most one name, the output folder's (default: the file name without extension).
  std::vector<std::string> cameras;
  std::string out_dir;  ///< created if missing
  FieldMode mode = FieldMode::kFieldNative;
  bool gray = false;    ///< write 8-bit luma pictures instead of BGR
  /// Media frames [first_frame, last_frame] only (-1: no bound). Bobbing still reads one
  /// frame either side of the range so the filter sees the same neighbours.
  std::int64_t first_frame = -1;
  std::int64_t last_frame = -1;
  /// Field order override (kUnknown: from the manifest / stream; DV PAL = bottom first).
  capture::FieldOrder field_order = capture::FieldOrder::kUnknown;
  /// Optional rig file: also write rig_top.yaml and rig_bottom.yaml (field-native geometry).
  std::string rig_path;
  /// How the field times in fields.csv are made (clock refit, frame clock fit, timestamp
  /// delay): give the timing stage's options so both agree.
  timing::TimingOptions timing;
  /// With exactly one camera: the name of its output folder (default: the camera's), e.g.
  /// its rig name when several node folders have cameras of the same name.
  std::string output_name;
  /// Only these pictures (the NNNNNN of the file names above); empty: every picture. A
  /// frame is decoded but not bobbed unless it or a neighbour holds a wanted picture (the
  /// filter sees the same neighbours either way), and reading stops after the last one.
  std::set<std::int64_t> pictures;
  /// Called after every picture written (progress; from the calling thread). May be empty.
  std::function<void()> on_picture;

  void Check() const;  ///< throws OptionsError naming the option
};

struct DeinterlaceCameraSummary {
  std::string camera;
  capture::FieldOrder field_order = capture::FieldOrder::kUnknown;
  std::int64_t frames = 0;    ///< media frames read within the range
  std::int64_t pictures = 0;  ///< pictures written
  int width = 0, height = 0;  ///< of the pictures written
};

struct DeinterlaceStageSummary {
  FieldMode mode = FieldMode::kFieldNative;
  std::vector<DeinterlaceCameraSummary> cameras;
  double seconds = 0;  ///< wall time
};

/// Runs the stage; progress on `log` (nullptr: silent). Throws InputError (file, camera
/// and frame named) on bad input, OptionsError on bad options.
DeinterlaceStageSummary RunDeinterlaceStage(const DeinterlaceStageOptions& options, std::FILE* log);

}  // namespace swimcap::processing::deinterlace

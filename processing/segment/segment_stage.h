// The segment stage over one camera (docs/processing.md "segment"): a background learned
// on an empty-scene source, frozen, applied to every picture of the camera's recording (or
// a frame range of it); silhouettes written losslessly with their areas.
//
// Sources (input and background) are what processing/deinterlace/media_source.h reads: a
// recorded take's node folder (manifest.json; the camera of that name), a video file or an
// image folder. The background is learned from the same kind of pictures as are segmented
// (fields of the same parity for field-native, bobbed fields for bob).
//
// Output (layout kCameraFolders, the one processing/hull/hull_stage.h reads):
//   <out_dir>/<camera>/frame_NNNNNN.png  0/255 8-bit masks (or field_NNNNNN.png, below)
//   <out_dir>/<camera>.area.csv          frame,area_px (kFrames) or picture,frame,field,area_px
// With `select`, masks are named by output number instead (below).
// Picture numbering: kFrames: NNNNNN = media frame index, full frame ("frame_");
// kFields (field-native): NNNNNN = 2 x frame + 0/1 (first/second field in time), a
// half-height mask of that field's rows ("field_"); kBob: the same numbering, full-height
// masks of the bobbed fields ("field_"). Layout kFlat (the segment CLI on plain files):
// <out_dir>/<camera>_NNNNNN.png, same numbering.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "processing/segment/segmenter.h"

namespace swimcap::processing::segment {

enum class Pictures : std::uint8_t { kFrames, kFields, kBob };
const char* PicturesName(Pictures pictures);
/// "frames", "fields", "bob"; throws OptionsError("pictures", ...).
Pictures ParsePictures(const std::string& name);

enum class Layout : std::uint8_t { kCameraFolders, kFlat };

struct SegmentStageOptions {
  std::string input;       ///< node folder, video file or image folder to segment
  std::string background;  ///< empty-scene source (node folder: the same camera name)
  std::string camera = "cam";  ///< camera name: in a node folder, the output names, mode
  std::string out_dir;     ///< created if missing
  SegmentOptions segment;  ///< segment.mode is set from the camera name if mode_from_name
  bool mode_from_name = true;
  /// Background pictures learned at most, evenly spread over the source (0 = all).
  int max_learn = 0;
  Pictures pictures = Pictures::kFrames;
  /// Bob filter for Pictures::kBob: "yadif" or "bwdif".
  std::string bob_filter = "bwdif";
  /// Media frames [first_frame, last_frame] of the input only (-1: no bound).
  std::int64_t first_frame = -1;
  std::int64_t last_frame = -1;
  Layout layout = Layout::kCameraFolders;
  /// Name of the outputs (folder, <name>.area.csv; default: `camera`), e.g. the rig name
  /// when several node folders have cameras of the same name.
  std::string output_name;
  /// Camera of the background node folder (default: `camera`).
  std::string background_camera;
  /// Only these pictures (picture number as above -> output numbers): each is segmented
  /// once and its mask written as frame_NNNNNN.png (kCameraFolders) for every output
  /// number, e.g. the frame sets that use that field; <name>.area.csv is then
  /// output,picture,frame,field,area_px. Reading stops after the last frame needed (and
  /// the bob filter's look-ahead). Empty: every picture under its own number.
  std::map<std::int64_t, std::vector<std::int64_t>> select;
  /// Called after every mask written with its output number (progress; from the calling
  /// thread). May be empty.
  std::function<void(std::int64_t)> on_mask;

  void Check() const;  ///< throws OptionsError naming the option
};

struct SegmentStageSummary {
  std::string camera;
  CameraMode mode = CameraMode::kLateral;
  int learned = 0;              ///< background pictures learned
  std::int64_t masks = 0;       ///< silhouettes written
  std::int64_t empty_masks = 0; ///< of them with no foreground pixel
  double mean_area_px = 0;
  double seconds = 0;           ///< wall time (learning + segmenting)
};

/// Runs the stage; progress on `log` (nullptr: silent). Throws InputError (file, camera,
/// frame named) on bad input, OptionsError on bad options.
SegmentStageSummary RunSegmentStage(const SegmentStageOptions& options, std::FILE* log);

}  // namespace swimcap::processing::segment

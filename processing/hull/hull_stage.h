// The hull stage over a take: silhouettes per camera per frame in, PLY meshes, surface
// point sets and a CSV out (docs/processing.md "hull").
//
// Input layout (what `swimcap-sim render` writes and the segment stage writes):
//   <silhouettes>/<camera>/frame_NNNNNN.png   8-bit grayscale, 0 = outside, 255 = inside
//                                             (>= 128 counts as inside), full frames
//                                             at the rig camera's size
// with <camera> the rig file's camera names. Frame numbers are those of the files; every
// used camera must have every frame (a missing file is an error naming it). Field-native
// input (HullStageOptions::field_table): the same layout with each silhouette one field
// (half height) and a table naming each camera's field per frame.
//
// Output in <out>/:
//   frame_NNNNNN.ply         binary little-endian PLY mesh (vertices, normals, triangles)
//   frame_NNNNNN.points.ply  surface vertices with normals only (tracking input)
//   hull.csv                 one row per frame (columns in kHullCsvColumns)
#pragma once

#include <cstdio>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "processing/hull/carver.h"
#include "processing/hull/surface.h"

namespace swimcap::processing::hull {

struct HullStageOptions {
  std::string rig_path;          ///< rig file (common/camera.h ReadRigFile)
  std::string silhouettes_dir;   ///< layout above
  std::string out_dir;           ///< created if missing
  HullOptions hull;              ///< carving (voxel size, volume, agreement, ROI margin, ...)
  SurfaceOptions surface;        ///< meshing
  int first_frame = -1;          ///< frames [first, last] only; -1 = no bound
  int last_frame = -1;
  bool keep_largest_component = false;  ///< mesh only the largest 6-connected component
  bool write_points = true;      ///< also write frame_NNNNNN.points.ply
  /// Field-native silhouettes: a CSV (columns `camera,frame,field`, field `top`, `bottom`
  /// or `frame`; camera = rig name) saying which field each used camera's silhouette of
  /// each frame holds. Such a silhouette has that field's size (CameraModel::ForField:
  /// the field's rows, half height) and is carved with that field's camera model, so one
  /// frame set may mix fields across cameras. A used camera's frame missing from the
  /// table is an error naming the table. Empty: full-frame silhouettes, `hull.field`
  /// applied to every camera (FieldRows). hull.field and hull.camera_fields must then be
  /// left at their defaults.
  std::string field_table;

  void Check() const;  ///< throws OptionsError
};

inline constexpr const char* kHullCsvColumns =
    "frame,voxels,volume_m3,vertices,triangles,components,largest_component_voxels,"
    "phantom_component_voxels,low_view_voxels,low_view_threshold,roi,empty_silhouettes,carve_ms,mesh_ms";

/// Field of each (rig camera name, frame) of a field table (format at
/// HullStageOptions::field_table).
using FieldTable = std::map<std::pair<std::string, int>, Field>;
/// Parsed with processing/io/csv.h ParseCsv (header optional, '#' comments, spaces
/// trimmed). Throws InputError naming `source`, the line and the column on malformed text
/// or a camera/frame given twice.
FieldTable ParseFieldTable(const std::string& text, const std::string& source);
FieldTable ReadFieldTable(const std::string& path);

struct HullStageSummary {
  int frames = 0;
  double mean_carve_ms = 0, mean_mesh_ms = 0;
  std::size_t table_bytes = 0;
  int frames_with_empty_hull = 0;
  /// Carvers (lookup tables) built: 1, or under field_table one per combination of the
  /// cameras' fields met (the last 4 are kept, fewer when their tables would pass 1 GiB).
  /// table_bytes: the most the kept carvers' tables held at once.
  int carvers_built = 0;
};

/// Runs the stage; progress and per-frame warnings on `log` (stderr in the CLI). Throws
/// InputError (file and field named) on bad input, OptionsError on bad options.
HullStageSummary RunHullStage(const HullStageOptions& options, std::FILE* log);

}  // namespace swimcap::processing::hull

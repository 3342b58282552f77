// The hull stage over a take: silhouettes per camera per frame in, PLY meshes, surface
// point sets and a CSV out (docs/processing.md "hull").
//
// Input layout (what `swimcap-sim render` writes and the segment stage writes):
//   <silhouettes>/<camera>/frame_NNNNNN.png   8-bit grayscale, 0 = outside, 255 = inside
//                                             (>= 128 counts as inside), full frames
//                                             at the rig camera's size
// with <camera> the rig file's camera names. Frame numbers are those of the files; every
// used camera must have every frame (a missing file is an error naming it).
//
// Output in <out>/:
//   frame_NNNNNN.ply         binary little-endian PLY mesh (vertices, normals, triangles)
//   frame_NNNNNN.points.ply  surface vertices with normals only (tracking input)
//   hull.csv                 one row per frame (columns in kHullCsvColumns)
#pragma once

#include <cstdio>
#include <string>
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

  void Check() const;  ///< throws OptionsError
};

inline constexpr const char* kHullCsvColumns =
    "frame,voxels,volume_m3,vertices,triangles,components,largest_component_voxels,"
    "phantom_component_voxels,low_view_voxels,low_view_threshold,roi,empty_silhouettes,carve_ms,mesh_ms";

struct HullStageSummary {
  int frames = 0;
  double mean_carve_ms = 0, mean_mesh_ms = 0;
  std::size_t table_bytes = 0;
  int frames_with_empty_hull = 0;
};

/// Runs the stage; progress and per-frame warnings on `log` (stderr in the CLI). Throws
/// InputError (file and field named) on bad input, OptionsError on bad options.
HullStageSummary RunHullStage(const HullStageOptions& options, std::FILE* log);

}  // namespace swimcap::processing::hull

#include "processing/hull/hull_stage.h"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "common/body/ply.h"
#include "common/time.h"
#include "processing/hull/phantom.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/io/progress.h"

namespace swimcap::processing::hull {

namespace fs = std::filesystem;

void HullStageOptions::Check() const {
  if (rig_path.empty()) throw OptionsError("rig", "required");
  if (silhouettes_dir.empty()) throw OptionsError("silhouettes", "required");
  if (out_dir.empty()) throw OptionsError("out", "required");
  if (first_frame >= 0 && last_frame >= 0 && last_frame < first_frame)
    throw OptionsError("frames", "last frame before the first");
  if (!field_table.empty() && (hull.field != Field::kFrame || !hull.camera_fields.empty()))
    throw OptionsError("field_table", "the table gives every camera's field: leave hull.field and camera_fields unset");
  hull.Check();
  surface.Check();
}

namespace {

const char* FieldWord(Field field) {
  return field == Field::kTop ? "top" : field == Field::kBottom ? "bottom" : "frame";
}

}  // namespace

FieldTable ParseFieldTable(const std::string& text, const std::string& source) {
  const CsvTable csv = ParseCsv(text, source, {"camera", "frame", "field"});
  FieldTable table;
  for (const CsvRecord& record : csv.records) {
    const std::string& camera = csv.Text(record, 0);
    const std::string& frame_text = csv.Text(record, 1);
    const std::string& field_text = csv.Text(record, 2);
    int frame = -1;
    const auto [ptr, ec] = std::from_chars(frame_text.data(), frame_text.data() + frame_text.size(), frame);
    if (ec != std::errc() || ptr != frame_text.data() + frame_text.size() || frame < 0)
      throw InputError(source, fmt::format("line {}: column 'frame'", record.line),
                       "expected a frame number >= 0, got '" + frame_text + "'");
    Field field;
    if (field_text == "top") field = Field::kTop;
    else if (field_text == "bottom") field = Field::kBottom;
    else if (field_text == "frame") field = Field::kFrame;
    else
      throw InputError(source, fmt::format("line {}: column 'field'", record.line),
                       "expected top, bottom or frame, got '" + field_text + "'");
    if (!table.emplace(std::make_pair(camera, frame), field).second)
      throw InputError(source, fmt::format("line {}", record.line),
                       fmt::format("camera {} frame {} given twice", camera, frame));
  }
  return table;
}

FieldTable ReadFieldTable(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot read the field table");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseFieldTable(text.str(), path);
}

namespace {

std::string FramePath(const std::string& dir, const std::string& camera, int frame) {
  return (fs::path(dir) / camera / fmt::format("frame_{:06}.png", frame)).string();
}

std::set<int> FramesOf(const std::string& dir, const std::string& camera) {
  const fs::path folder = fs::path(dir) / camera;
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw InputError(folder.string(), "camera " + camera, "no silhouette folder for this rig camera");
  static const std::regex pattern("frame_([0-9]{6,9})\\.png");
  std::set<int> frames;
  for (const auto& entry : fs::directory_iterator(folder)) {
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, m, pattern)) frames.insert(std::stoi(m[1].str()));
  }
  return frames;
}

// `camera`: the model the silhouette is carved with (a field's model for a field).
cv::Mat ReadSilhouette(const std::string& path, const CameraModel& camera, Field field = Field::kFrame) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "camera " + camera.name, "silhouette file missing");
  cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty()) throw InputError(path, "", "cannot decode the image");
  if (image.type() != CV_8UC1)
    throw InputError(path, "", "expected an 8-bit single-channel silhouette (0/255)");
  if (image.cols != camera.intrinsics.width || image.rows != camera.intrinsics.height)
    throw InputError(path, "size",
                     fmt::format("image is {}x{}, {}rig camera '{}' is {}x{}", image.cols, image.rows,
                                 field == Field::kFrame ? "" : fmt::format("the {} field of ", FieldWord(field)),
                                 camera.name, camera.intrinsics.width, camera.intrinsics.height));
  return image;
}

// Indices into rig.cameras of the cameras carving (as Carver::rig_indices, which checks
// the rest of the options).
std::vector<int> UsedRigIndices(const Rig& rig, const HullOptions& hull) {
  for (const std::string& name : hull.exclude_cameras)
    if (!rig.Find(name)) throw OptionsError("exclude_cameras", fmt::format("camera '{}' is not in the rig", name));
  std::vector<int> used;
  for (std::size_t i = 0; i < rig.cameras.size(); ++i)
    if (std::find(hull.exclude_cameras.begin(), hull.exclude_cameras.end(), rig.cameras[i].name) ==
        hull.exclude_cameras.end())
      used.push_back(static_cast<int>(i));
  return used;
}

bool TouchesRoi(const HullReport& report, const VoxelGrid& grid, const VoxelRange& roi) {
  if (report.voxels == 0) return true;
  const VoxelRange hull = VoxelRange::FromBox(grid, report.bounds);
  const Eigen::Vector3i n(grid.nx, grid.ny, grid.nz);
  for (int a = 0; a < 3; ++a) {
    if (hull.lo[a] <= roi.lo[a] && roi.lo[a] > 0) return true;
    if (hull.hi[a] >= roi.hi[a] && roi.hi[a] < n[a]) return true;
  }
  return false;
}

}  // namespace

HullStageSummary RunHullStage(const HullStageOptions& options, std::FILE* log) {
  options.Check();
  Result<Rig> rig = ReadRigFile(options.rig_path);
  if (!rig) throw InputError(options.rig_path, "", rig.error().message);
  const bool field_native = !options.field_table.empty();
  const FieldTable field_table = field_native ? ReadFieldTable(options.field_table) : FieldTable{};
  HullStageSummary summary;
  // Carvers by the used cameras' fields (a single one without a field table), the most
  // recently used last; at most kKeptCarvers, and as many as fit in kKeptBytes of tables
  // with the next one, are kept (each holds its tables and threads).
  // All cover the same grid, so ROI and reports carry over from one to the next.
  constexpr std::size_t kKeptCarvers = 4;
  constexpr std::size_t kKeptBytes = std::size_t{1} << 30;
  std::vector<std::pair<std::vector<Field>, std::unique_ptr<Carver>>> carvers;
  std::size_t table_bytes_held = 0;
  auto carver_for = [&](const std::vector<Field>& fields, const std::vector<int>& rig_indices) -> const Carver& {
    for (std::size_t n = 0; n < carvers.size(); ++n)
      if (carvers[n].first == fields) {
        std::rotate(carvers.begin() + static_cast<long>(n), carvers.begin() + static_cast<long>(n) + 1, carvers.end());
        return *carvers.back().second;
      }
    const std::size_t each = carvers.empty() ? 0 : table_bytes_held / carvers.size();
    while (!carvers.empty() && (carvers.size() >= kKeptCarvers || table_bytes_held + each > kKeptBytes)) {
      table_bytes_held -= carvers.front().second->table_bytes();
      carvers.erase(carvers.begin());
    }
    HullOptions hull = options.hull;
    for (std::size_t c = 0; c < fields.size(); ++c) hull.camera_fields[rig->cameras[rig_indices[c]].name] = fields[c];
    carvers.emplace_back(fields, std::make_unique<Carver>(*rig, hull));
    ++summary.carvers_built;
    table_bytes_held += carvers.back().second->table_bytes();
    summary.table_bytes = std::max(summary.table_bytes, table_bytes_held);
    if (log && field_native)
      std::fprintf(log, "hull: lookup tables for fields %s\n", [&] {
        std::string list;
        for (std::size_t c = 0; c < fields.size(); ++c)
          list += fmt::format("{}{}={}", c ? "," : "", rig->cameras[rig_indices[c]].name, FieldWord(fields[c]));
        return list;
      }().c_str());
    return *carvers.back().second;
  };
  const std::vector<int> rig_indices = UsedRigIndices(*rig, options.hull);
  const int n_cams = static_cast<int>(rig_indices.size());

  // Frames: the union over the used cameras, then every camera must have each.
  std::set<int> frames;
  std::vector<std::set<int>> per_camera;
  for (int idx : rig_indices) {
    per_camera.push_back(FramesOf(options.silhouettes_dir, rig->cameras[idx].name));
    frames.insert(per_camera.back().begin(), per_camera.back().end());
  }
  std::vector<int> selected;
  for (int f : frames)
    if ((options.first_frame < 0 || f >= options.first_frame) && (options.last_frame < 0 || f <= options.last_frame))
      selected.push_back(f);
  if (selected.empty())
    throw InputError(options.silhouettes_dir, "", "no frame_NNNNNN.png silhouettes (in the frame range)");
  for (int c = 0; c < n_cams; ++c)
    for (int f : selected) {
      const std::string& name = rig->cameras[rig_indices[c]].name;
      if (!per_camera[c].count(f))
        throw InputError(FramePath(options.silhouettes_dir, name, f), "camera " + name,
                         "silhouette file missing (other cameras have this frame)");
      if (field_native && !field_table.count({name, f}))
        throw InputError(options.field_table, fmt::format("camera {} frame {}", name, f),
                         "no field given for this silhouette");
    }
  // Fields of every used camera in frame f ({} without a table: the first carver's).
  auto fields_of = [&](int f) {
    std::vector<Field> fields;
    if (!field_native) return fields;
    for (int idx : rig_indices) fields.push_back(field_table.at({rig->cameras[idx].name, f}));
    return fields;
  };
  const Carver* carver = &carver_for(fields_of(selected.front()), rig_indices);
  const VoxelGrid grid = carver->grid();  // the same for every carver

  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) throw InputError(options.out_dir, "", "cannot create the output folder: " + ec.message());
  const std::string csv_path = (fs::path(options.out_dir) / "hull.csv").string();
  std::ofstream csv(csv_path);
  if (!csv) throw InputError(csv_path, "", "cannot write");
  csv << kHullCsvColumns << '\n';
  const int low_view = options.hull.report_min_views ? options.hull.report_min_views : n_cams;

  if (log)
    std::fprintf(log, "hull: %d cameras, %dx%dx%d voxels of %.1f mm, tables %.1f MiB, %zu frames%s\n", n_cams, grid.nx,
                 grid.ny, grid.nz, grid.voxel_size * 1e3, carver->table_bytes() / 1048576.0, selected.size(),
                 field_native ? " (field-native silhouettes)" : "");
  ProgressBar progress("hull", static_cast<long>(selected.size()), log);
  Occupancy occ, largest;
  HullReport previous;
  // A frame's silhouettes are read while the previous frame is carved, and its meshes are
  // written while the next one is (the carver's threads are busy only in carving and
  // meshing). Reading needs only the rig, the options and the field table.
  struct Silhouettes {
    std::vector<cv::Mat> sils;
    std::vector<std::string> empty;  // cameras whose silhouette has no inside pixel
  };
  auto read_frame = [&](int f) {
    Silhouettes out;
    out.sils.resize(static_cast<std::size_t>(n_cams));
    const std::vector<Field> fields = fields_of(f);
    for (int c = 0; c < n_cams; ++c) {
      const CameraModel& full = rig->cameras[rig_indices[c]];
      const std::string path = FramePath(options.silhouettes_dir, full.name, f);
      cv::Mat& sil = out.sils[static_cast<std::size_t>(c)];
      sil = field_native ? ReadSilhouette(path, full.ForField(fields[c]), fields[c])  // the carver's model
                         : FieldRows(ReadSilhouette(path, full), options.hull.field);
      if (cv::countNonZero(sil) == 0) out.empty.push_back(full.name);
    }
    return out;
  };
  std::future<Silhouettes> next = std::async(std::launch::async, read_frame, selected.front());
  std::future<void> written;  // the previous frame's PLY files
  for (std::size_t n = 0; n < selected.size(); ++n) {
    const int f = selected[n];
    const std::vector<Field> fields = fields_of(f);
    if (field_native) carver = &carver_for(fields, rig_indices);
    Silhouettes frame = next.get();
    if (n + 1 < selected.size()) next = std::async(std::launch::async, read_frame, selected[n + 1]);
    const std::vector<cv::Mat>& sils = frame.sils;
    const std::vector<std::string>& empty = frame.empty;
    const MonotonicTime t0 = NowMonotonic();
    VoxelRange roi = VoxelRange::All(grid);
    bool used_roi = false;
    if (options.hull.roi_margin > 0 && previous.voxels > 0) {
      Eigen::AlignedBox3d box = previous.bounds;
      box.min().array() -= options.hull.roi_margin;
      box.max().array() += options.hull.roi_margin;
      roi = VoxelRange::FromBox(grid, box);
      used_roi = true;
    }
    // CarveStats::kept bounds the hull: the report and the mesh skip the empty grid.
    Occupancy* largest_out = options.keep_largest_component ? &largest : nullptr;
    CarveStats stats;
    carver->CarveInto(sils, roi, occ, &stats);
    HullReport report = AnalyzeHull(occ, grid, carver->views(), low_view, largest_out, stats.kept);
    if (used_roi && TouchesRoi(report, grid, roi)) {  // the subject left the ROI: carve everything
      roi = VoxelRange::All(grid);
      used_roi = false;
      carver->CarveInto(sils, roi, occ, &stats);
      report = AnalyzeHull(occ, grid, carver->views(), low_view, largest_out, stats.kept);
    }
    const MonotonicTime t1 = NowMonotonic();
    const body::Mesh mesh = SurfaceMesh(options.keep_largest_component ? largest : occ, grid, options.surface,
                                        stats.kept, &carver->pool());
    const MonotonicTime t2 = NowMonotonic();
    const std::string stem = (fs::path(options.out_dir) / fmt::format("frame_{:06}", f)).string();
    if (written.valid()) written.get();  // the previous frame's files are written (or their error thrown)
    written = std::async(std::launch::async, [&options, stem, mesh] {
      if (Status s = body::WritePlyFile(mesh, stem + ".ply"); !s) throw InputError(stem + ".ply", "", s.error().message);
      if (options.write_points) {
        body::Mesh points;
        points.vertices = mesh.vertices;
        points.normals = mesh.normals;
        if (Status s = body::WritePlyFile(points, stem + ".points.ply"); !s)
          throw InputError(stem + ".points.ply", "", s.error().message);
      }
    });
    const double carve_ms = ToMilliseconds(t1 - t0), mesh_ms = ToMilliseconds(t2 - t1);
    std::string empty_list;
    for (const std::string& e : empty) empty_list += (empty_list.empty() ? "" : ";") + e;
    csv << fmt::format("{},{},{:.6f},{},{},{},{},{},{},{},{},{},{:.3f},{:.3f}\n", f, report.voxels, report.volume_m3,
                       mesh.vertices.size(), mesh.triangles.size(), report.components,
                       report.largest_component_voxels, report.phantom_component_voxels, report.low_view_voxels,
                       low_view, used_roi ? "tracked" : "full", empty_list, carve_ms, mesh_ms);
    if (log && !empty.empty())
      std::fprintf(log, "hull: frame %d: empty silhouette from %s%s\n", f, empty_list.c_str(),
                   carver->allowed_rejections() == 0 ? ": the hull is empty (use --min-agree to outvote a bad camera)"
                                                     : "");
    if (log && report.voxels == 0) std::fprintf(log, "hull: frame %d: EMPTY HULL (no voxel survives)\n", f);
    if (log && (report.phantom_component_voxels > 0))
      std::fprintf(log, "hull: frame %d: phantom volume: %zu voxels in %zu components apart from the largest\n", f,
                   report.phantom_component_voxels, report.components - 1);
    summary.frames_with_empty_hull += report.voxels == 0;
    summary.mean_carve_ms += carve_ms;
    summary.mean_mesh_ms += mesh_ms;
    ++summary.frames;
    previous = report;
    progress.Advance();
  }
  if (written.valid()) written.get();
  progress.Finish();
  summary.mean_carve_ms /= summary.frames;
  summary.mean_mesh_ms /= summary.frames;
  return summary;
}

}  // namespace swimcap::processing::hull

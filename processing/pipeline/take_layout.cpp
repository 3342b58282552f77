// The take as the pipeline sees it: node folders, cameras with their rig names, the frame
// sets written by the timing stage.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <map>
#include <set>

#include <fmt/format.h>

#include "capture/recording/sidecar/manifest.h"
#include "processing/io/csv.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/timing/take_parts.h"

namespace swimcap::processing::pipeline {
namespace {
namespace fs = std::filesystem;
}  // namespace

std::string FrameName(std::int64_t set) { return fmt::format("frame_{:06d}", set); }

std::vector<std::string> FilesUnder(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    if (e.path().filename() == "stage.json" && e.path().parent_path() == fs::path(dir)) continue;
    if (e.path().filename().string().ends_with(".tmp")) continue;
    out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> NodeFolders(const std::string& take_dir) {
  std::error_code ec;
  if (!fs::is_directory(take_dir, ec)) throw InputError(take_dir, "", "not a folder");
  if (fs::exists(fs::path(take_dir) / "manifest.json")) return {fs::absolute(take_dir).lexically_normal().string()};
  std::vector<std::string> nodes;
  for (const auto& e : fs::directory_iterator(take_dir))
    if (e.is_directory() && fs::exists(e.path() / "manifest.json"))
      nodes.push_back(fs::absolute(e.path()).lexically_normal().string());
  std::sort(nodes.begin(), nodes.end());
  if (nodes.empty()) throw InputError(take_dir, "", "no manifest.json in it or in its subfolders (not a take folder)");
  return nodes;
}

std::vector<TakeCamera> ListTakeCameras(const std::string& take_dir, const TakeOptions& options, const Rig* rig) {
  namespace rec = capture::recording;
  std::vector<TakeCamera> cameras;
  std::set<std::string> used_keys;
  for (const std::string& node_dir : NodeFolders(take_dir)) {
    const std::string manifest_path = (fs::path(node_dir) / "manifest.json").string();
    auto manifest = rec::ReadManifest(manifest_path);
    if (!manifest) throw InputError("", "", manifest.error().message);
    for (const rec::ManifestCamera& mc : manifest->cameras) {
      TakeCamera c;
      c.node_dir = node_dir;
      c.node = fs::path(node_dir).filename().string();
      c.camera = mc.name;
      c.manifest = manifest_path;
      const std::string qualified = c.node + "/" + c.camera;
      if (auto it = options.camera_names.find(qualified); it != options.camera_names.end()) {
        c.rig_name = it->second;
        used_keys.insert(qualified);
      } else if (auto it2 = options.camera_names.find(c.camera); it2 != options.camera_names.end()) {
        c.rig_name = it2->second;
        used_keys.insert(c.camera);
      } else {
        c.rig_name = c.camera;
      }
      for (const std::string& f : mc.files) c.media_files.push_back((fs::path(node_dir) / f).string());
      c.frames_csv = (fs::path(node_dir) / mc.frames_csv).string();
      if (c.media_files.empty()) throw InputError(manifest_path, "cameras[" + mc.name + "].files", "no media files");
      const timing::CameraParts parts = timing::ReadCameraParts(node_dir, mc.name);
      for (std::size_t k = 1; k < parts.manifests.size(); ++k)
        c.part_files.insert(c.part_files.end(), {parts.manifests[k], parts.frames_csv[k]});
      for (std::size_t f = mc.files.size(); f < parts.files.size(); ++f)
        c.part_files.push_back((fs::path(node_dir) / parts.files[f]).string());
      cameras.push_back(std::move(c));
    }
  }
  for (const auto& [key, value] : options.camera_names)
    if (!used_keys.count(key))
      throw InputError(options.rig.empty() ? "pipeline config" : "pipeline config",
                       "take.cameras." + key, "no camera of the take is called '" + key + "'");
  std::map<std::string, std::string> seen;
  for (const TakeCamera& c : cameras) {
    const std::string who = c.node + "/" + c.camera;
    if (auto [it, fresh] = seen.emplace(c.rig_name, who); !fresh)
      throw InputError(c.manifest, "cameras[" + c.camera + "]",
                       fmt::format("{} and {} both map to rig camera '{}' (name them in [take.cameras])", it->second,
                                   who, c.rig_name));
    if (rig && rig->Find(c.rig_name) == nullptr)
      throw InputError(c.manifest, "cameras[" + c.camera + "]",
                       fmt::format("camera {} is not in the rig as '{}' (map it in [take.cameras])", who, c.rig_name));
  }
  if (rig) {
    // Rig order: the order of the rig's cameras (what the hull stage uses).
    std::vector<TakeCamera> ordered;
    for (const CameraModel& m : rig->cameras)
      for (const TakeCamera& c : cameras)
        if (c.rig_name == m.name) ordered.push_back(c);
    cameras = std::move(ordered);
  }
  return cameras;
}

FrameSetTable ReadFrameSets(const std::string& path) {
  // Header: set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns,...
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot read");
  std::string header;
  std::getline(in, header);
  std::vector<std::string> columns;
  {
    std::stringstream ss(header);
    std::string c;
    while (std::getline(ss, c, ',')) columns.push_back(c);
  }
  if (columns.size() < 5 || columns[0] != "set" || columns[1] != "instant_ns" || (columns.size() - 2) % 3 != 0)
    throw InputError(path, "line 1", "not a frame-set table (set,instant_ns,<cam>_frame,<cam>_field,<cam>_residual_ns...)");
  FrameSetTable table;
  for (std::size_t i = 2; i < columns.size(); i += 3) {
    const std::string& f = columns[i];
    if (!f.ends_with("_frame")) throw InputError(path, "line 1", "column '" + f + "': expected <camera>_frame");
    table.cameras.push_back(f.substr(0, f.size() - 6));
  }
  std::string line;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    std::vector<std::string> v;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) v.push_back(c);
    if (line.back() == ',') v.emplace_back();
    if (v.size() != columns.size())
      throw InputError(path, fmt::format("line {}", line_no),
                       fmt::format("{} fields, expected {}", v.size(), columns.size()));
    timing::FrameSet set;
    try {
      set.index = std::stoll(v[0]);
      set.instant = SessionTime::FromNs(std::stoll(v[1]));
      for (std::size_t k = 0; k < table.cameras.size(); ++k) {
        timing::FieldRef ref;
        ref.frame = std::stoll(v[2 + 3 * k]);
        ref.field = v[3 + 3 * k].empty() ? 0 : std::stoi(v[3 + 3 * k]);
        ref.residual = Duration(v[4 + 3 * k].empty() ? 0 : std::stoll(v[4 + 3 * k]));
        set.cameras.push_back(ref);
      }
    } catch (const std::exception&) {
      throw InputError(path, fmt::format("line {}", line_no), "expected integers");
    }
    table.sets.push_back(std::move(set));
  }
  return table;
}

std::vector<std::int64_t> OverlaySets(const FrameSetTable& sets, int count) {
  std::vector<std::int64_t> out;
  const std::size_t n = sets.sets.size();
  if (n == 0 || count <= 0) return out;
  for (int i = 0; i < count && i < static_cast<int>(n); ++i) {
    const std::int64_t s = sets.sets[(n - 1) * static_cast<std::size_t>(i + 1) / static_cast<std::size_t>(count + 1)].index;
    if (out.empty() || out.back() != s) out.push_back(s);
  }
  return out;
}

std::vector<const TakeCamera*> OverlayCameras(const StageContext& ctx) {
  std::vector<const TakeCamera*> out;
  if (ctx.cameras.empty()) return out;
  out.push_back(&ctx.cameras.front());
  if (ctx.cameras.size() > 1) out.push_back(&ctx.cameras.back());
  return out;
}

nlohmann::json MoveColumnsToSummary(const std::string& path, const std::vector<std::string>& columns) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot read");
  const auto split = [](const std::string& line) {
    std::vector<std::string> v;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) v.push_back(c);
    if (!line.empty() && line.back() == ',') v.emplace_back();
    return v;
  };
  const auto join = [](const std::vector<std::string>& v, const std::vector<bool>& drop) {
    std::string out;
    bool first = true;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (drop[i]) continue;
      out += (first ? "" : ",") + v[i];
      first = false;
    }
    return out + "\n";
  };
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = split(line);
  std::vector<bool> drop(header.size(), false);
  std::vector<std::size_t> moved;
  for (const std::string& name : columns) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw InputError(path, "line 1", "no column '" + name + "'");
    drop[static_cast<std::size_t>(it - header.begin())] = true;
    moved.push_back(static_cast<std::size_t>(it - header.begin()));
  }
  std::string text = join(header, drop);
  std::vector<double> sum(moved.size(), 0), max(moved.size(), 0);
  std::int64_t rows = 0;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    const std::vector<std::string> v = split(line);
    if (v.size() != header.size())
      throw InputError(path, fmt::format("line {}", line_no), fmt::format("{} fields, expected {}", v.size(), header.size()));
    for (std::size_t k = 0; k < moved.size(); ++k) {
      double x = 0;
      try {
        x = std::stod(v[moved[k]]);
      } catch (const std::exception&) {
        throw InputError(path, fmt::format("line {}: {}", line_no, header[moved[k]]), "expected a number");
      }
      sum[k] += x;
      max[k] = std::max(max[k], x);
    }
    text += join(v, drop);
    ++rows;
  }
  in.close();
  {
    std::ofstream out(path, std::ios::trunc);
    out << text;
    if (!out.flush()) throw InputError(path, "", "write failed");
  }
  nlohmann::json summary = nlohmann::json::object();
  for (std::size_t k = 0; k < moved.size(); ++k)
    summary[header[moved[k]]] = {{"mean", rows > 0 ? sum[k] / static_cast<double>(rows) : 0.0}, {"max", max[k]}};
  return summary;
}

std::string StageContext::StageDir(Stage stage) const {
  return (fs::path(processed_dir) / StageName(stage)).string();
}

}  // namespace swimcap::processing::pipeline

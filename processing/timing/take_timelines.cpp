// Reading a take's timing inputs: manifests, frames.csv sidecars, clock-sync samples.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "capture/recording/sidecar/manifest.h"
#include "processing/io/input_error.h"
#include "processing/timing/frame_sets.h"
#include "processing/timing/take_parts.h"

namespace swimcap::processing::timing {
namespace {

namespace fs = std::filesystem;
namespace rec = capture::recording;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot read");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<clock::SyncSample> ReadSamples(const fs::path& folder, const rec::Manifest& manifest) {
  fs::path samples_path;
  if (!manifest.clock.samples_file.empty())
    samples_path = folder / manifest.clock.samples_file;
  else if (fs::exists(folder / "clock_samples.csv"))
    samples_path = folder / "clock_samples.csv";
  if (samples_path.empty()) return {};
  return ParseClockSamplesCsv(ReadText(samples_path), samples_path.string());
}

// A node folder and its part folders (take_parts.h): each camera one timeline over every
// part; the clock-sync exchanges of every part together (the same host clock throughout).
void AddNode(const fs::path& folder, std::vector<CameraTimeline>& out) {
  const fs::path manifest_path = folder / "manifest.json";
  Result<rec::Manifest> manifest = rec::ReadManifest(manifest_path.string());
  if (!manifest) throw InputError("", "", manifest.error().message);  // names the file already
  std::vector<clock::SyncSample> samples;
  for (const std::string& part : NodeParts(folder.string())) {
    Result<rec::Manifest> m = part == folder.string() ? manifest : rec::ReadManifest((fs::path(part) / "manifest.json").string());
    if (!m) throw InputError("", "", m.error().message);
    const std::vector<clock::SyncSample> s = ReadSamples(part, *m);
    samples.insert(samples.end(), s.begin(), s.end());
  }
  for (const rec::ManifestCamera& cam : manifest->cameras) {
    CameraTimeline t;
    t.name = cam.name;
    CameraParts parts = ReadCameraParts(folder.string(), cam.name);
    t.frames = std::move(parts.frames);
    if (parts.part_begin.size() > 1) t.part_begin = std::move(parts.part_begin);
    t.interlaced = cam.format.field_order != "progressive";
    if (cam.format.rate_num <= 0 || cam.format.rate_den <= 0)
      throw InputError(manifest_path.string(), fmt::format("cameras[{}].format.rate", cam.name),
                       fmt::format("frame rate {}/{} is not positive", cam.format.rate_num, cam.format.rate_den));
    t.frame_period = FramePeriod(cam.format.rate_num, cam.format.rate_den);
    t.clock_samples = samples;
    out.push_back(std::move(t));
  }
}

}  // namespace

std::vector<CameraTimeline> ReadTakeTimelines(const std::string& folder) {
  std::vector<CameraTimeline> cameras;
  const fs::path take(folder);
  if (fs::exists(take / "manifest.json")) {
    AddNode(take, cameras);
    return cameras;
  }
  std::error_code ec;
  if (!fs::is_directory(take, ec)) throw InputError(folder, "", "not a folder");
  std::vector<fs::path> nodes;
  for (const auto& e : fs::directory_iterator(take))
    if (e.is_directory() && fs::exists(e.path() / "manifest.json")) nodes.push_back(e.path());
  std::sort(nodes.begin(), nodes.end());
  if (nodes.empty()) throw InputError(folder, "", "no manifest.json in it or in its subfolders");
  for (const fs::path& n : nodes) AddNode(n, cameras);
  return cameras;
}

}  // namespace swimcap::processing::timing

#include "processing/timing/take_parts.h"

#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "processing/io/input_error.h"

namespace swimcap::processing::timing {

namespace fs = std::filesystem;
namespace rec = capture::recording;

std::vector<std::string> NodeParts(const std::string& node_dir) {
  std::vector<std::string> parts{node_dir};
  std::error_code ec;
  for (int k = 2;; ++k) {
    const fs::path part = fs::path(node_dir) / fmt::format("part{}", k);
    if (!fs::exists(part / "manifest.json", ec)) break;
    parts.push_back(part.string());
  }
  return parts;
}

CameraParts ReadCameraParts(const std::string& node_dir, const std::string& camera) {
  CameraParts out;
  std::int64_t next_index = 0;  // first media index of the next part
  bool first = true;
  for (const std::string& part : NodeParts(node_dir)) {
    const std::string manifest_path = (fs::path(part) / "manifest.json").string();
    Result<rec::Manifest> manifest = rec::ReadManifest(manifest_path);
    if (!manifest) throw InputError("", "", manifest.error().message);  // names the file already
    const rec::ManifestCamera* mc = manifest->Find(camera);
    if (mc == nullptr) {
      if (!first) continue;
      std::string known;
      for (const rec::ManifestCamera& c : manifest->cameras) known += (known.empty() ? "" : ", ") + c.name;
      throw InputError(manifest_path, "cameras", fmt::format("no camera '{}' (it has: {})", camera, known));
    }
    if (first) out.camera = *mc;
    const std::string csv = (fs::path(part) / mc->frames_csv).string();
    Result<rec::FramesCsv> frames = rec::ReadFramesCsv(csv);
    if (!frames) throw InputError(csv, "", frames.error().message);
    const fs::path prefix = fs::path(part).lexically_relative(node_dir);
    const std::uint32_t segment_base = static_cast<std::uint32_t>(out.files.size());
    for (const std::string& f : mc->files)
      out.files.push_back(first ? f : (prefix / f).string());
    out.part_begin.push_back(out.frames.size());
    std::int64_t highest = next_index - 1;
    for (rec::FrameRecord r : frames->records) {
      if (r.index >= 0) {
        r.index += next_index;
        highest = std::max(highest, r.index);
      }
      r.segment += segment_base;
      out.frames.push_back(r);
    }
    next_index = highest + 1;
    out.frames_csv.push_back(csv);
    out.manifests.push_back(manifest_path);
    first = false;
  }
  return out;
}

}  // namespace swimcap::processing::timing

// `swimcap-process merge`: joins TAKE/processed/parts/<first>-<last>/ into TAKE/processed/.
//
// Timing and truth must be the same in every part (same outputs digest) and are taken from
// the first. The per-frame stages (fields, segment, hull) must have the same options,
// software version and timing, and ranges that follow each other without gap or overlap;
// their per-frame files are moved, their CSV tables concatenated (one header), and a
// merged stage record written whose range is the union. A later `run` without --frames
// then finds them up to date and goes on with track.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

struct Part {
  fs::path dir;
  std::map<std::string, StageRecord> records;
};

/// Appends the rows of `from` (without its header) to `to` (with the header when new).
void AppendCsv(const fs::path& from, const fs::path& to) {
  std::ifstream in(from);
  if (!in) throw InputError(from.string(), "", "cannot read");
  const bool fresh = !fs::exists(to);
  std::ofstream out(to, std::ios::app);
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    if (first) {
      first = false;
      if (!fresh) continue;
    }
    out << line << '\n';
  }
  if (!out.flush()) throw InputError(to.string(), "", "write failed");
}

/// Sorts the data rows of a CSV (keeps the header) the way a whole run writes them: by the
/// numeric column `key`, within groups of column `group` (-1: none) kept in the order they
/// first appear (fields.csv and areas.csv are written camera by camera).
void SortCsvBy(const fs::path& path, int key, int group) {
  std::ifstream in(path);
  std::string header, line;
  std::getline(in, header);
  std::map<std::string, int> group_rank;
  std::vector<std::pair<std::pair<int, long long>, std::string>> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (static_cast<int>(cells.size()) <= std::max(key, group))
      throw InputError(path.string(), "", "short line '" + line + "'");
    const int rank = group < 0 ? 0 : group_rank.emplace(cells[group], static_cast<int>(group_rank.size())).first->second;
    long long k = 0;
    try {
      k = std::stoll(cells[key]);
    } catch (const std::exception&) {
      throw InputError(path.string(), "", "cannot sort by column " + std::to_string(key) + " of '" + line + "'");
    }
    rows.push_back({{rank, k}, line});
  }
  in.close();
  std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::ofstream out(path, std::ios::trunc);
  out << header << '\n';
  for (const auto& r : rows) out << r.second << '\n';
}

}  // namespace

std::vector<std::string> MergeParts(const std::string& take_dir_in) {
  const fs::path take_dir = fs::absolute(take_dir_in).lexically_normal();
  const fs::path processed = take_dir / "processed";
  const fs::path parts_dir = processed / "parts";
  std::error_code ec;
  if (!fs::is_directory(parts_dir, ec)) throw InputError(parts_dir.string(), "", "no parts to merge (run --frames first)");
  std::vector<Part> parts;
  for (const auto& e : fs::directory_iterator(parts_dir))
    if (e.is_directory()) parts.push_back({e.path(), {}});
  if (parts.empty()) throw InputError(parts_dir.string(), "", "no parts to merge");
  for (Part& p : parts)
    for (Stage s : kAllStages)
      if (auto r = ReadStageRecord((p.dir / StageName(s)).string())) {
        if (r->status != "done")
          throw InputError((p.dir / StageName(s) / "stage.json").string(), "status", "the part's stage did not finish");
        p.records[StageName(s)] = *r;
      }
  std::sort(parts.begin(), parts.end(), [](const Part& a, const Part& b) {
    const auto first = [](const Part& p) {
      auto it = p.records.find("fields");
      return it == p.records.end() ? 0 : it->second.first_set;
    };
    return first(a) < first(b);
  });

  std::vector<std::string> lines;
  std::map<std::string, StageRecord> merged;  // records written into processed/
  const auto upstream_of = [&](Stage s) {
    std::vector<std::pair<std::string, std::string>> up;
    for (Stage d : UpstreamOf(s))
      if (merged.count(StageName(d))) up.emplace_back(StageName(d), merged[StageName(d)].OutputsDigest());
    std::sort(up.begin(), up.end());
    return up;
  };
  for (Stage s : {Stage::kTiming, Stage::kTruth, Stage::kFields, Stage::kSegment, Stage::kHull}) {
    const std::string name = StageName(s);
    int have = 0;
    for (const Part& p : parts) have += p.records.count(name) ? 1 : 0;
    if (have == 0) continue;
    if (have != static_cast<int>(parts.size()))
      throw InputError(parts_dir.string(), name, "only some parts ran this stage");
    const StageRecord& first = parts.front().records.at(name);
    for (const Part& p : parts) {
      const StageRecord& r = p.records.at(name);
      const std::string where = (p.dir / name / "stage.json").string();
      if (r.options != first.options) throw InputError(where, "options", "differ from the first part's");
      if (r.software_version != first.software_version)
        throw InputError(where, "software_version", "differs from the first part's");
      const bool whole_take = s == Stage::kTiming || s == Stage::kTruth;
      if (whole_take && r.OutputsDigest() != first.OutputsDigest())
        throw InputError(where, "outputs", "differ from the first part's (the parts were timed differently)");
    }
    const fs::path target = processed / name;
    fs::remove_all(target, ec);
    fs::create_directories(target);
    StageRecord out = first;
    out.upstream = upstream_of(s);
    out.outputs.clear();
    out.wall_seconds = 0;
    if (s == Stage::kTiming || s == Stage::kTruth) {
      for (const std::string& f : FilesUnder((parts.front().dir / name).string())) {
        const fs::path rel = fs::path(f).lexically_relative(parts.front().dir / name);
        fs::create_directories((target / rel).parent_path());
        fs::copy_file(f, target / rel, fs::copy_options::overwrite_existing);
      }
      out.wall_seconds = first.wall_seconds;
      lines.push_back(fmt::format("{}: the same in all {} parts, taken from {}", name, parts.size(),
                                  parts.front().dir.filename().string()));
    } else {
      std::int64_t expected = first.first_set;
      for (const Part& p : parts) {
        const StageRecord& r = p.records.at(name);
        if (r.first_set != expected)
          throw InputError((p.dir / name / "stage.json").string(), "first_set",
                           fmt::format("part starts at frame set {}, expected {} ({} between parts)", r.first_set,
                                       expected, r.first_set > expected ? "a gap" : "an overlap"));
        expected = r.last_set + 1;
        out.wall_seconds += r.wall_seconds;
        for (const std::string& f : FilesUnder((p.dir / name).string())) {
          const fs::path rel = fs::path(f).lexically_relative(p.dir / name);
          fs::create_directories((target / rel).parent_path());
          if (rel.extension() == ".csv")
            AppendCsv(f, target / rel);
          else
            fs::rename(f, target / rel);
        }
      }
      out.first_set = first.first_set;
      out.last_set = expected - 1;
      // Per-camera tables in camera folders (the deinterlace stage's fields.csv) and
      // hull.csv are keyed by their first column; the stage-folder tables by camera, set.
      for (const std::string& f : FilesUnder(target.string())) {
        if (fs::path(f).extension() != ".csv") continue;
        if (fs::path(f).filename() == "hull.csv" || fs::path(f).parent_path() != target)
          SortCsvBy(f, 0, -1);
        else
          SortCsvBy(f, 1, 0);
      }
      lines.push_back(fmt::format("{}: frame sets {}..{} from {} parts", name, out.first_set, out.last_set,
                                  parts.size()));
    }
    out.summary["merged_parts"] = parts.size();
    for (const std::string& f : FilesUnder(target.string())) out.outputs.push_back(StampFile(f, take_dir.string()));
    WriteStageRecord(out, target.string());
    merged[name] = out;
  }
  fs::remove_all(parts_dir, ec);
  lines.push_back("merged into " + processed.string() + " (run without --frames to go on with track)");
  return lines;
}

}  // namespace swimcap::processing::pipeline

// Stage "report": a self-contained HTML page (plots inline as SVG, pictures as PNG data
// URIs, no network), the same plots as PNG files and the tables as CSV.
//
// Plots are drawn by gnuplot (Debian gnuplot-nox; svg and pngcairo terminals) from data
// files this stage writes; nothing is drawn by hand. Overlays (JPEG) are the fields stage's
// pictures with our silhouette outline, the hull surface points and the tracked joint
// centres projected through the rig (OpenCV drawing).
//
// Outputs in processed/report/: report.html, plots/*.png, plots/*.svg, data/*.dat (the
// plotted numbers), tables/*.csv, overlays/*.jpg.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/atomic_file.h"
#include "common/body/ply.h"
#include "processing/io/input_error.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/pipeline/report_html.h"
#include "processing/pipeline/stage_options.h"

namespace swimcap::processing::pipeline {
namespace {

namespace fs = std::filesystem;

/// A CSV with a header, every cell as text; missing file = empty table.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int Col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  }
  double Num(std::size_t row, int col) const {
    if (col < 0 || static_cast<std::size_t>(col) >= rows[row].size() || rows[row][col].empty()) return NAN;
    try {
      return std::stod(rows[row][col]);
    } catch (const std::exception&) {
      return NAN;
    }
  }
  bool empty() const { return rows.empty(); }
};

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::stringstream ss(line);
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

Table ReadTable(const fs::path& path) {
  Table t;
  std::ifstream in(path);
  if (!in) return t;
  std::string line;
  while (std::getline(in, line) && (line.empty() || line[0] == '#')) {
  }
  t.header = SplitCsv(line);
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') t.rows.push_back(SplitCsv(line));
  return t;
}

std::string Esc(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

/// An HTML table of a CSV (at most `max_rows` rows).
std::string HtmlTable(const Table& t, std::size_t max_rows = 200) {
  if (t.header.empty()) return "<p class=missing>(no data)</p>";
  std::string h = "<table><tr>";
  for (const auto& c : t.header) h += "<th>" + Esc(c) + "</th>";
  h += "</tr>";
  for (std::size_t r = 0; r < t.rows.size() && r < max_rows; ++r) {
    h += "<tr>";
    for (const auto& c : t.rows[r]) h += "<td>" + Esc(c) + "</td>";
    h += "</tr>";
  }
  h += "</table>";
  if (t.rows.size() > max_rows) h += fmt::format("<p>({} more rows in the CSV)</p>", t.rows.size() - max_rows);
  return h;
}

class Plotter {
 public:
  explicit Plotter(fs::path dir) : dir_(std::move(dir)) {
    fs::create_directories(dir_ / "plots");
    fs::create_directories(dir_ / "data");
  }
  /// Writes data/<name>.dat.
  std::string Data(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / "data" / (name + ".dat");
    std::ofstream out(p);
    out << text;
    if (!out.flush()) throw InputError(p.string(), "", "write failed");
    return p.string();
  }
  /// Writes the script and starts gnuplot on `body` (everything after the terminal/output
  /// lines) in the background, twice: SVG and PNG. Returns a marker that Inline() replaces
  /// with the SVG text (the plots draw while the rest of the page is made, in parallel).
  std::string Plot(const std::string& name, const std::string& body, int width = 900, int height = 320) {
    const fs::path svg = dir_ / "plots" / (name + ".svg");
    const fs::path png = dir_ / "plots" / (name + ".png");
    const fs::path script = dir_ / "data" / (name + ".gp");
    {
      std::ofstream out(script);
      out << "set encoding utf8\nset datafile missing 'nan'\n";
      out << fmt::format("set terminal svg size {},{} dynamic noenhanced font 'Sans,11'\nset output '{}'\n", width, height,
                         svg.string());
      out << body << "\nunset output\n";
      out << fmt::format("set terminal pngcairo size {},{} noenhanced font 'Sans,10'\nset output '{}'\nreplot\nunset output\n",
                         width, height, png.string());
      if (!out.flush()) throw InputError(script.string(), "", "write failed");
    }
    const std::string marker = "<!--swimcap plot " + name + "-->";
    plots_.emplace_back(marker, std::async(std::launch::async, [script, svg] { return RunGnuplot(script, svg); }));
    return marker;
  }
  /// `html` with every plot's marker replaced by its SVG; rethrows a plot's failure.
  std::string Inline(std::string html) {
    for (auto& [marker, svg] : plots_) {
      const std::string text = svg.get();
      if (const auto at = html.find(marker); at != std::string::npos) html.replace(at, marker.size(), text);
    }
    plots_.clear();
    return html;
  }

 private:
  static std::string RunGnuplot(const fs::path& script, const fs::path& svg) {
    const std::string command = "gnuplot '" + script.string() + "' 2>&1";
    // "e": close-on-exec, so a gnuplot started by another thread does not hold this pipe.
    std::FILE* pipe = ::popen(command.c_str(), "re");
    if (pipe == nullptr) throw std::runtime_error("cannot run gnuplot");
    std::string output;
    char buffer[512];
    while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
    const int status = ::pclose(pipe);
    if (status != 0) {
      if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
        throw std::runtime_error("gnuplot not found (install the Debian package gnuplot-nox)");
      throw std::runtime_error("gnuplot failed on " + script.string() + ": " + output);
    }
    auto text = ReadFileToString(svg.string());
    if (!text) throw InputError(svg.string(), "", text.error().message);
    // Inline SVG: drop the XML prolog and doctype.
    std::string s = *text;
    const auto at = s.find("<svg");
    return at == std::string::npos ? s : s.substr(at);
  }

  fs::path dir_;
  // Marker and SVG of each plot started (a std::async future: its destructor waits, so a
  // report that fails elsewhere still waits for its gnuplots).
  std::vector<std::pair<std::string, std::future<std::string>>> plots_;
};

std::string Figure(const std::string& svg, const std::string& caption, const std::string& png_name) {
  return "<figure>" + svg + "<figcaption>" + Esc(caption) + " <a href=\"plots/" + png_name +
         ".png\">PNG</a></figcaption></figure>\n";
}

std::string JsonNumber(const nlohmann::json& j, const char* key, const char* fmt_spec, const char* none = "—") {
  if (!j.contains(key) || !j[key].is_number()) return none;
  return fmt::format(fmt::runtime(fmt_spec), j[key].get<double>());
}

const char* kAxes[] = {"x", "y", "z"};
const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"};

}  // namespace

nlohmann::json ReportOptionsJson(const StageContext& ctx) {
  return {{"title", ctx.options->report.title}, {"overlays", ctx.options->report.overlays}};
}

std::vector<std::string> ReportInputs(const StageContext& ctx) { return {ctx.options->take.rig}; }

nlohmann::json RunReport(StageContext& ctx) {
  const fs::path dir = ctx.StageDir(Stage::kReport);
  const fs::path timing_dir = ctx.StageDir(Stage::kTiming), truth_dir = ctx.StageDir(Stage::kTruth),
                 seg_dir = ctx.StageDir(Stage::kSegment), hull_dir = ctx.StageDir(Stage::kHull),
                 track_dir = ctx.StageDir(Stage::kTrack), kin_dir = ctx.StageDir(Stage::kKinematics),
                 eval_dir = ctx.StageDir(Stage::kEvaluate), fields_dir = ctx.StageDir(Stage::kFields);
  fs::create_directories(dir / "tables");
  fs::create_directories(dir / "overlays");
  Plotter plot(dir);
  const int n_plots = 9 + ctx.options->report.overlays;
  ctx.progress->StageStart("report", n_plots, "items");
  HtmlPage page(ctx.options->report.title);

  // Stage records: wall time, options, version.
  std::map<std::string, StageRecord> records;
  for (Stage s : kAllStages) {
    if (s == Stage::kReport) continue;
    if (auto r = ReadStageRecord(ctx.StageDir(s))) records[StageName(s)] = *r;
  }
  const nlohmann::json timing_summary = records.count("timing") ? records["timing"].summary : nlohmann::json();
  const nlohmann::json kin_summary = records.count("kinematics") ? records["kinematics"].summary : nlohmann::json();
  const nlohmann::json eval_summary = records.count("evaluate") ? records["evaluate"].summary : nlohmann::json();
  const nlohmann::json track_summary = records.count("track") ? records["track"].summary : nlohmann::json();

  // ---- summary
  {
    std::string s = "<table class=summary>";
    const auto row = [&](const std::string& k, const std::string& v) { s += "<tr><th>" + Esc(k) + "</th><td>" + v + "</td></tr>"; };
    row("take", Esc(ctx.take_dir));
    for (const std::string& f : ctx.failures) row("FAILED", "<span class=missing>" + Esc(f) + "</span>");
    std::string cams;
    for (const TakeCamera& c : ctx.cameras) cams += (cams.empty() ? "" : ", ") + c.rig_name + " (" + c.node + ")";
    row("cameras", Esc(cams));
    row("frame sets", fmt::format("{} ({} .. {}), every {:.0f} ms", timing_summary.value("sets", 0), ctx.first_set,
                                  ctx.last_set, ToMilliseconds(ctx.options->timing.field_interval)));
    if (!eval_summary.is_null()) {
      row("camera sync error (max |sync|, vs truth)", JsonNumber(eval_summary, "max_abs_sync_ms", "{:.3f} ms"));
      row("silhouette IoU vs truth (mean / min)", JsonNumber(eval_summary, "iou_mean", "{:.3f}") + " / " +
                                                      JsonNumber(eval_summary, "iou_min", "{:.3f}"));
      row("hull volume error vs true body (mean ± sd)",
          JsonNumber(eval_summary, "volume_error_pct_mean", "{:+.1f} %") + " ± " +
              JsonNumber(eval_summary, "volume_error_pct_sd", "{:.1f} %"));
    }
    if (kin_summary.contains("overall_rmse_m") && kin_summary["overall_rmse_m"].get<double>() >= 0)
      row("joint-centre RMSE vs truth", fmt::format("{:.1f} mm", kin_summary["overall_rmse_m"].get<double>() * 1000));
    if (!track_summary.is_null())
      row("tracking", fmt::format("{} frames, {} with a lost segment, mean residual {:.1f} mm",
                                  track_summary.value("frames", 0), track_summary.value("diverged", 0),
                                  track_summary.value("mean_rms_mm", 0.0)));
    double total = 0;
    std::string walls;
    for (Stage st : kAllStages) {
      auto it = records.find(StageName(st));
      if (it == records.end()) continue;
      total += it->second.wall_seconds;
      walls += fmt::format("{}{} {:.1f} s", walls.empty() ? "" : ", ", it->first, it->second.wall_seconds);
    }
    row("wall time per stage", Esc(walls) + fmt::format(" (total {:.1f} s before this report)", total));
    row("software", Esc(std::string("swimcap ") + SoftwareVersion()));
    s += "</table>";
    page.Section("Summary", s);
  }

  // ---- kinematics: trajectories, velocities, angles, phases, comparison
  const Table joints = ReadTable(kin_dir / "joints.csv");
  const Table velocities = ReadTable(kin_dir / "velocities.csv");
  const Table angles = ReadTable(kin_dir / "angles.csv");
  const Table phases = ReadTable(kin_dir / "phases.csv");
  std::vector<std::string> joint_names;
  for (const std::string& h : joints.header)
    if (h.size() > 4 && h.ends_with("_x_m")) joint_names.push_back(h.substr(0, h.size() - 4));
  std::string phase_lines;  // gnuplot arrows at phase markers of the first joint listed
  {
    std::set<double> seen;
    const int tc = phases.Col("time_s"), ac = phases.Col("axis");
    for (std::size_t r = 0; r < phases.rows.size(); ++r) {
      if (ac >= 0 && phases.rows[r][ac] != "x" && phases.rows[r][ac] != "0") continue;
      const double t = phases.Num(r, tc);
      if (std::isfinite(t) && seen.insert(t).second)
        phase_lines += fmt::format("set arrow from {:.4f}, graph 0 to {:.4f}, graph 1 nohead lc rgb '#999999' dt 3\n", t, t);
    }
  }
  std::string kin_html;
  if (!joints.empty() && !joint_names.empty()) {
    // Truth per joint.
    std::map<std::string, std::string> truth_data;
    if (ctx.has_truth) {
      const Table t = ReadTable(truth_dir / "joints.csv");
      const int tc = t.Col("scene_time_ns"), jc = t.Col("joint");
      for (std::size_t r = 0; r < t.rows.size(); ++r)
        truth_data[t.rows[r][jc]] += fmt::format("{:.6f} {} {} {}\n", t.Num(r, tc) * 1e-9, t.rows[r][jc + 1],
                                                 t.rows[r][jc + 2], t.rows[r][jc + 3]);
    }
    for (int axis = 0; axis < 3; ++axis) {
      std::string cmd = phase_lines + fmt::format("set xlabel 'time (s)'\nset ylabel '{} (m)'\nset key outside right\nset grid\nplot ",
                                                  kAxes[axis]);
      const std::string data = plot.Data("joints", [&] {
        std::string d;
        const int tc = joints.Col("time_s");
        for (std::size_t r = 0; r < joints.rows.size(); ++r) {
          d += fmt::format("{}", joints.Num(r, tc));
          for (const std::string& j : joint_names)
            for (const char* a : kAxes) d += fmt::format(" {}", joints.Num(r, joints.Col(j + "_" + a + "_m")));
          d += "\n";
        }
        return d;
      }());
      for (std::size_t j = 0; j < joint_names.size(); ++j) {
        cmd += fmt::format("{}'{}' using 1:{} with lines lw 2 lc rgb '{}' title '{}'", j ? ", " : "", data,
                           2 + 3 * j + axis, kColours[j % 8], joint_names[j]);
        if (truth_data.count(joint_names[j])) {
          const std::string td = plot.Data("truth_" + joint_names[j], truth_data[joint_names[j]]);
          cmd += fmt::format(", '{}' using 1:{} with lines dt 2 lc rgb '{}' title 'truth'", td, 2 + axis, kColours[j % 8]);
        }
      }
      const std::string name = fmt::format("trajectory_{}", kAxes[axis]);
      kin_html += Figure(plot.Plot(name, cmd), fmt::format("Joint-centre trajectories, {} axis (solid: tracked; dashed: "
                                                           "ground truth; dotted verticals: stroke phase markers from "
                                                           "the wrist's x-velocity sign changes).", kAxes[axis]),
                         name);
    }
    ctx.progress->Advance(3);
  }
  if (!velocities.empty()) {
    std::string cmd = phase_lines + "set xlabel 'time (s)'\nset ylabel 'velocity (m/s)'\nset key outside right\nset grid\nset multiplot layout 1,3\n";
    std::string d;
    const int tc = velocities.Col("time_s");
    std::vector<std::string> vj;
    for (const std::string& h : velocities.header)
      if (h.ends_with("_vx_m_s")) vj.push_back(h.substr(0, h.size() - 7));
    for (std::size_t r = 0; r < velocities.rows.size(); ++r) {
      d += fmt::format("{}", velocities.Num(r, tc));
      for (const std::string& j : vj)
        for (const char* a : kAxes) d += fmt::format(" {}", velocities.Num(r, velocities.Col(j + "_v" + a + "_m_s")));
      d += "\n";
    }
    const std::string data = plot.Data("velocities", d);
    for (int axis = 0; axis < 3; ++axis) {
      cmd += fmt::format("set title 'v{}'\n{}plot ", kAxes[axis], axis ? "unset key\n" : "set key top left\n");
      for (std::size_t j = 0; j < vj.size(); ++j)
        cmd += fmt::format("{}'{}' using 1:{} with lines lw 2 lc rgb '{}' title '{}'", j ? ", " : "", data,
                           2 + 3 * j + axis, kColours[j % 8], vj[j]);
      cmd += "\n";
    }
    cmd += "unset multiplot";
    kin_html += Figure(plot.Plot("velocities", cmd, 1200, 340),
                       "Joint-centre velocities (Butterworth-filtered positions, central differences).", "velocities");
  }
  ctx.progress->Advance();
  if (!angles.empty()) {
    std::string cmd = phase_lines + "set xlabel 'time (s)'\nset ylabel 'angle (deg)'\nset key outside right\nset grid\nplot ";
    const int tc = angles.Col("time_s");
    std::string d;
    std::vector<int> cols;
    for (std::size_t i = 0; i < angles.header.size(); ++i)
      if (angles.header[i].ends_with("_flexion_deg")) cols.push_back(static_cast<int>(i));
    for (std::size_t r = 0; r < angles.rows.size(); ++r) {
      d += fmt::format("{}", angles.Num(r, tc));
      for (int c : cols) d += fmt::format(" {}", angles.Num(r, c));
      d += "\n";
    }
    const std::string data = plot.Data("angles", d);
    for (std::size_t k = 0; k < cols.size(); ++k)
      cmd += fmt::format("{}'{}' using 1:{} with lines lw 2 lc rgb '{}' title '{}'", k ? ", " : "", data, 2 + k,
                         kColours[k % 8], angles.header[cols[k]]);
    kin_html += Figure(plot.Plot("angles", cmd), "Joint flexion angles (Grood & Suntay, clinical signs).", "angles");
    kin_html += "<p>All three angles of every joint: <a href=\"tables/angles.csv\">tables/angles.csv</a>.</p>";
  }
  ctx.progress->Advance();
  const Table comparison = ReadTable(kin_dir / "comparison.csv");
  if (!comparison.empty()) {
    kin_html += "<h3>Joint centres against the ground truth (RMSD, mm)</h3>" + HtmlTable(comparison);
  }
  if (!phases.empty()) kin_html += "<h3>Phase markers</h3>" + HtmlTable(phases, 40);
  page.Section("Kinematics", kin_html.empty() ? "<p class=missing>(the track and kinematics stages did not run)</p>" : kin_html);

  // ---- timing quality
  {
    std::string h;
    const Table sets = ReadTable(timing_dir / "frame_sets.csv");
    const int ic = sets.Col("instant_ns");
    std::string d;
    std::vector<std::string> cams;
    for (const std::string& c : sets.header)
      if (c.ends_with("_residual_ns")) cams.push_back(c.substr(0, c.size() - 12));
    const double t0 = sets.empty() ? 0 : sets.Num(0, ic);
    for (std::size_t r = 0; r < sets.rows.size(); ++r) {
      d += fmt::format("{:.4f}", (sets.Num(r, ic) - t0) * 1e-9);
      for (const std::string& c : cams) {
        const bool missing = sets.Num(r, sets.Col(c + "_frame")) < 0;
        d += missing ? " nan" : fmt::format(" {:.4f}", sets.Num(r, sets.Col(c + "_residual_ns")) * 1e-6);
      }
      d += "\n";
    }
    const std::string data = plot.Data("residuals", d);
    std::string cmd = "set xlabel 'time since the first frame set (s)'\nset ylabel 'field time - set instant (ms)'\nset key outside right\nset grid\nplot ";
    for (std::size_t k = 0; k < cams.size(); ++k)
      cmd += fmt::format("{}'{}' using 1:{} with linespoints pt 7 ps 0.4 lc rgb '{}' title '{}'", k ? ", " : "", data, 2 + k,
                         kColours[k % 8], cams[k]);
    h += Figure(plot.Plot("timing_residuals", cmd),
                "Per-camera residual of every frame set over the take: the field each camera contributes lies this far "
                "from the set's instant (free-running cameras: a constant phase plus drift; a jump of a field interval "
                "is a dropped frame; gaps: no field).",
                "timing_residuals");
    h += "<h3>Per camera (timing stage)</h3>" + HtmlTable(ReadTable(timing_dir / "cameras.csv"));
    if (ctx.has_truth) {
      h += "<h3>Timestamps against the true capture instants</h3><p>mean = recorded minus true (includes the delivery "
           "latency every host timestamp carries); sync = mean minus the mean of all cameras, the misalignment "
           "between cameras.</p>" +
           HtmlTable(ReadTable(eval_dir / "timing_errors.csv")) + HtmlTable(ReadTable(eval_dir / "nodes.csv"));
    }
    page.Section("Timing quality and drops", h);
  }
  ctx.progress->Advance();

  // ---- segmentation and hull
  {
    std::string h;
    const Table hull = ReadTable(hull_dir / "hull.csv");
    std::string d;
    const Table volume = ReadTable(eval_dir / "volume.csv");
    std::map<long, double> true_volume;
    for (std::size_t r = 0; r < volume.rows.size(); ++r)
      true_volume[std::lround(volume.Num(r, 0))] = volume.Num(r, volume.Col("true_m3"));
    for (std::size_t r = 0; r < hull.rows.size(); ++r) {
      const long f = std::lround(hull.Num(r, hull.Col("frame")));
      const auto tv = true_volume.find(f);
      d += fmt::format("{} {:.6f} {}\n", f, hull.Num(r, hull.Col("volume_m3")) * 1000,
                       tv == true_volume.end() ? std::string("nan") : fmt::format("{:.6f}", tv->second * 1000));
    }
    const std::string data = plot.Data("hull_volume", d);
    std::string cmd = "set xlabel 'frame set'\nset ylabel 'volume (litres)'\nset key top left\nset grid\nplot '" + data +
                      "' using 1:2 with lines lw 2 lc rgb '#1f77b4' title 'visual hull'";
    if (!true_volume.empty())
      cmd += ", '" + data + "' using 1:3 with points pt 7 ps 0.8 lc rgb '#d62728' title 'true body inside the volume'";
    h += Figure(plot.Plot("hull_volume", cmd),
                "Hull volume over the take (a visual hull from few views over-approximates the body; the volume also "
                "cuts the legs where the capture volume ends).",
                "hull_volume");
    if (ctx.has_truth) {
      const Table iou = ReadTable(eval_dir / "iou.csv");
      std::map<std::string, std::vector<double>> per;
      for (std::size_t r = 0; r < iou.rows.size(); ++r) per[iou.rows[r][1]].push_back(iou.Num(r, 2));
      std::string t = "<table><tr><th>camera</th><th>IoU mean</th><th>IoU min</th><th>sets</th></tr>";
      for (const auto& [cam, v] : per) {
        double sum = 0, mn = 1;
        for (double x : v) sum += x, mn = std::min(mn, x);
        t += fmt::format("<tr><td>{}</td><td>{:.3f}</td><td>{:.3f}</td><td>{}</td></tr>", Esc(cam),
                         sum / static_cast<double>(v.size()), mn, v.size());
      }
      t += "</table>";
      h += "<h3>Silhouettes against the truth</h3>" + t;
    }
    h += "<h3>Hull per frame set</h3>" + HtmlTable(hull, 30);
    page.Section("Silhouettes and visual hulls", h);
  }
  ctx.progress->Advance();

  // ---- overlays
  {
    std::string h;
    const Table tj = ReadTable(track_dir / "joints.csv");  // frame,joint,x,y,z
    // The pictures the fields stage wrote for the overlay sets: fields.csv camera,set,...,picture.
    const Table pictures = ReadTable(fields_dir / "fields.csv");
    std::map<std::pair<std::string, long>, std::string> picture_of;
    const int pc = pictures.Col("picture");
    for (std::size_t r = 0; r < pictures.rows.size() && pc >= 0; ++r)
      if (pictures.rows[r].size() > static_cast<std::size_t>(pc) && !pictures.rows[r][static_cast<std::size_t>(pc)].empty())
        picture_of[{pictures.rows[r][0], std::lround(pictures.Num(r, 1))}] = pictures.rows[r][static_cast<std::size_t>(pc)];
    hull::FieldTable mask_fields;  // field-native masks: the field each holds
    if (fs::exists(seg_dir / "fields.csv")) mask_fields = hull::ReadFieldTable((seg_dir / "fields.csv").string());
    std::vector<std::int64_t> frames;
    try {
      frames = OverlaySets(ReadFrameSets((timing_dir / "frame_sets.csv").string()), ctx.options->report.overlays);
    } catch (const std::exception& e) {
      ctx.progress->Log(std::string("report: no overlays: ") + e.what());
    }
    h += "<div class=overlays>";
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const long f = static_cast<long>(frames[i]);
      for (const TakeCamera* overlay_camera : OverlayCameras(ctx)) {
        const TakeCamera& cam = *overlay_camera;
        const CameraModel* model = ctx.rig.Find(cam.rig_name);
        auto file = picture_of.find({cam.rig_name, f});
        if (file == picture_of.end()) continue;
        cv::Mat picture = cv::imread((fields_dir / file->second).string(), cv::IMREAD_COLOR);
        cv::Mat mask = cv::imread((seg_dir / cam.rig_name / (FrameName(f) + ".png")).string(), cv::IMREAD_GRAYSCALE);
        if (picture.empty() || mask.empty() || model == nullptr) continue;
        auto mf = mask_fields.find({cam.rig_name, static_cast<int>(f)});
        if (mf != mask_fields.end()) mask = FieldMaskToFrame(mask, mf->second, picture.rows);
        // Hull surface points (red), silhouette outline (green), tracked joints (yellow).
        const std::string points = (hull_dir / (FrameName(f) + ".points.ply")).string();
        if (fs::exists(points)) {
          auto mesh = body::ReadPlyFile(points);
          if (mesh) {
            for (std::size_t v = 0; v < mesh->vertices.size(); v += 3) {
              auto px = model->Project(mesh->vertices[v]);
              if (px && model->InImage(*px)) cv::circle(picture, cv::Point(cvRound(px->x()), cvRound(px->y())), 1, {40, 40, 230}, -1);
            }
          }
        }
        std::vector<std::vector<cv::Point>> contours;
        cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
        cv::drawContours(picture, contours, -1, {60, 220, 60}, 2);
        for (std::size_t r = 0; r < tj.rows.size(); ++r) {
          if (std::lround(tj.Num(r, 0)) != f) continue;
          auto px = model->Project(Eigen::Vector3d(tj.Num(r, 2), tj.Num(r, 3), tj.Num(r, 4)));
          if (px && model->InImage(*px)) cv::circle(picture, cv::Point(cvRound(px->x()), cvRound(px->y())), 5, {0, 230, 255}, 2);
        }
        cv::Mat small;
        cv::resize(picture, small, cv::Size(picture.cols / 2, picture.rows / 2), 0, 0, cv::INTER_AREA);
        const std::string name = fmt::format("overlay_{}_{}.jpg", FrameName(f), cam.rig_name);
        std::vector<unsigned char> png;  // JPEG: a fifth of the PNG's size in the page
        cv::imencode(".jpg", small, png, {cv::IMWRITE_JPEG_QUALITY, 88});
        std::ofstream((dir / "overlays" / name).string(), std::ios::binary)
            .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
        h += "<figure><img alt=\"overlay\" src=\"data:image/jpeg;base64," + Base64(png) + "\"><figcaption>" +
             Esc(fmt::format("{} at frame set {}", cam.rig_name, f)) + "</figcaption></figure>";
      }
      ctx.progress->Advance();
    }
    h += "</div><p>Green: our silhouette outline. Red: the hull's surface points projected into the camera. Yellow "
         "circles: tracked joint centres.</p>";
    page.Section("Hull and model overlays", h);
  }

  // ---- calibration
  {
    std::string t =
        "<table><tr><th>camera</th><th>size</th><th>fx</th><th>fy</th><th>cx</th><th>cy</th><th>k1</th><th>k2</th>"
        "<th>p1</th><th>p2</th><th>k3</th><th>centre x</th><th>y</th><th>z (m)</th></tr>";
    std::string csv = "camera,width,height,fx,fy,cx,cy,k1,k2,p1,p2,k3,centre_x_m,centre_y_m,centre_z_m\n";
    for (const CameraModel& m : ctx.rig.cameras) {
      const Intrinsics& k = m.intrinsics;
      const Eigen::Vector3d c = m.CentreInWorld();
      t += fmt::format("<tr><td>{}</td><td>{}x{}</td><td>{:.1f}</td><td>{:.1f}</td><td>{:.1f}</td><td>{:.1f}</td>"
                       "<td>{:.4f}</td><td>{:.4f}</td><td>{:.5f}</td><td>{:.5f}</td><td>{:.4f}</td><td>{:.3f}</td>"
                       "<td>{:.3f}</td><td>{:.3f}</td></tr>",
                       Esc(m.name), k.width, k.height, k.fx, k.fy, k.cx, k.cy, k.k1, k.k2, k.p1, k.p2, k.k3, c.x(),
                       c.y(), c.z());
      csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", m.name, k.width, k.height, k.fx, k.fy, k.cx,
                         k.cy, k.k1, k.k2, k.p1, k.p2, k.k3, c.x(), c.y(), c.z());
    }
    t += "</table><p>Rig file: " + Esc(ctx.options->take.rig) + "</p>";
    std::ofstream(dir / "tables" / "calibration.csv") << csv;
    page.Section("Calibration", t);
  }
  ctx.progress->Advance();

  // ---- stage records
  {
    std::string t = "<table><tr><th>stage</th><th>wall (s)</th><th>frame sets</th><th>options</th></tr>";
    for (Stage st : kAllStages) {
      auto it = records.find(StageName(st));
      if (it == records.end()) continue;
      t += fmt::format("<tr><td>{}</td><td>{:.1f}</td><td>{}</td><td><code>{}</code></td></tr>", it->first,
                       it->second.wall_seconds,
                       it->second.last_set >= it->second.first_set
                           ? fmt::format("{}..{}", it->second.first_set, it->second.last_set)
                           : std::string("all"),
                       Esc(it->second.options.dump()));
    }
    t += "</table>";
    page.Section("How this was made", t + "<p>Each stage's record (inputs with sizes, times and hashes, outputs, "
                                          "software version): <code>processed/&lt;stage&gt;/stage.json</code>.</p>");
  }

  // Tables beside the report.
  const std::pair<fs::path, const char*> tables[] = {
      {timing_dir / "cameras.csv", "timing_cameras.csv"}, {timing_dir / "frame_sets.csv", "frame_sets.csv"},
      {hull_dir / "hull.csv", "hull.csv"},                {kin_dir / "comparison.csv", "rmsd.csv"},
      {kin_dir / "joints.csv", "joints.csv"},             {kin_dir / "velocities.csv", "velocities.csv"},
      {kin_dir / "angles.csv", "angles.csv"},             {kin_dir / "phases.csv", "phases.csv"},
      {eval_dir / "timing_errors.csv", "timing_errors.csv"}, {eval_dir / "iou.csv", "iou.csv"},
      {eval_dir / "volume.csv", "volume.csv"},            {seg_dir / "areas.csv", "silhouette_areas.csv"},
      {track_dir / "track.csv", "track.csv"}};
  for (const auto& [from, to] : tables) {
    std::error_code ec;
    if (fs::exists(from)) fs::copy_file(from, dir / "tables" / to, fs::copy_options::overwrite_existing, ec);
  }
  ctx.progress->Advance();
  const std::string html_path = (dir / "report.html").string();
  const std::string html = plot.Inline(page.Render());
  if (Status st = WriteFileAtomically(html_path, html); !st) throw InputError(html_path, "", st.error().message);
  return {{"html", html_path}};
}

}  // namespace swimcap::processing::pipeline

// CLI of the calib stage: `swimcap-process calib intrinsics|extrinsics|underwater|export-toml`.
// Flags map one to one onto the stage's Options structs (defaults shown by --help).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/camera.h"
#include "processing/calib/control_points.h"
#include "processing/calib/extrinsics.h"
#include "processing/calib/intrinsics.h"
#include "processing/calib/toml_export.h"
#include "processing/calib/underwater_calibration.h"
#include "processing/io/input_error.h"

namespace swimcap::processing {
namespace calib {
namespace {

namespace fs = std::filesystem;

BoardGeometry ParseBoard(const std::string& text, double square_size_m) {
  BoardGeometry board;
  board.square_size_m = square_size_m;
  char x = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &board.cols, &x, &board.rows, &extra) != 3 || (x != 'x' && x != 'X'))
    throw OptionsError("board", fmt::format("expected inner corners as COLSxROWS, e.g. 9x6, got '{}'", text));
  return board;
}

/// Reads and merges rig files (cameras of all of them, names unique across files).
Rig ReadRigs(const std::vector<std::string>& paths) {
  Rig merged;
  std::map<std::string, std::string> owner;
  for (const std::string& path : paths) {
    Result<Rig> rig = ReadRigFile(path);
    if (!rig) throw InputError("", "", rig.error().message);
    for (CameraModel& camera : rig->cameras) {
      if (auto [it, inserted] = owner.emplace(camera.name, path); !inserted)
        throw InputError(path, "camera " + camera.name, "camera name also used in " + it->second);
      merged.cameras.push_back(std::move(camera));
    }
    if (!merged.volume && rig->volume) merged.volume = rig->volume;
  }
  return merged;
}

void WriteRig(const Rig& rig, const std::string& path) {
  const Status status = WriteRigFile(rig, path);
  if (!status) throw InputError(path, "", "cannot write rig: " + status.error().message);
}

std::string TablePath(const std::string& dir, const std::string& output, const std::string& suffix) {
  const fs::path base = dir.empty() ? fs::path(output).parent_path() : fs::path(dir);
  return (base / (fs::path(output).stem().string() + suffix)).string();
}

void SetVolumeFromPoints(Rig& rig, const ControlPoints& points) {
  if (rig.volume) return;
  Eigen::AlignedBox3d box;
  for (const auto& [name, p] : points.point_in_world) box.extend(p);
  if ((box.max().array() > box.min().array()).all()) rig.volume = box;
}

// ---- intrinsics ----------------------------------------------------------------------
struct IntrinsicsCli {
  std::string input, output, errors_csv, board = "9x6";
  double square_size = 0.025;
  IntrinsicsOptions options;
};

void RunIntrinsics(IntrinsicsCli& cli) {
  cli.options.board = ParseBoard(cli.board, cli.square_size);
  cli.options.Check();
  const IntrinsicsResult r = CalibrateIntrinsics(cli.input, cli.options);
  const Intrinsics& in = r.intrinsics;
  std::printf("calib intrinsics: %s, %dx%d, board %dx%d inner corners of %.4g m\n", cli.input.c_str(), in.width,
              in.height, r.board.cols, r.board.rows, r.board.square_size_m);
  std::printf("  views: %zu with the board (%d used, %zu rejected as outliers), %zu without\n", r.views.size(),
              r.views_used(), r.views.size() - static_cast<std::size_t>(r.views_used()), r.no_board.size());
  for (const ViewError& v : r.views)
    std::printf("  %-9s %7.3f px  %s\n", v.rejected ? "REJECTED" : "used", v.rms_px, v.source.c_str());
  constexpr std::size_t kListed = 12;  // a video can have hundreds of frames without the board
  for (std::size_t i = 0; i < r.no_board.size() && i < kListed; ++i) std::printf("  no board  %s\n", r.no_board[i].c_str());
  if (r.no_board.size() > kListed) std::printf("  no board  ... and %zu more\n", r.no_board.size() - kListed);
  std::printf("  fx %.3f fy %.3f cx %.3f cy %.3f  k1 %.6f k2 %.6f p1 %.6f p2 %.6f k3 %.6f\n", in.fx, in.fy, in.cx,
              in.cy, in.k1, in.k2, in.p1, in.p2, in.k3);
  std::printf("  reprojection RMS %.4f px\n", r.rms_px);
  WriteIntrinsicsFile(r, cli.options.camera_name, cli.output);
  std::printf("  wrote %s\n", cli.output.c_str());
  if (!cli.errors_csv.empty()) {
    std::string csv = "source,rms_px,rejected\n";
    for (const ViewError& v : r.views) csv += fmt::format("{},{:.6f},{}\n", v.source, v.rms_px, v.rejected ? 1 : 0);
    WriteTextFile(cli.errors_csv, csv);
    std::printf("  wrote %s\n", cli.errors_csv.c_str());
  }
}

void AddIntrinsics(CLI::App& calib) {
  auto cli = std::make_shared<IntrinsicsCli>();
  CLI::App* cmd = calib.add_subcommand(
      "intrinsics", "Camera matrix and distortion from checkerboard images (folder or glob) or a video");
  cmd->add_option("--input,-i", cli->input, "Folder of images, glob pattern ('shots/left*.jpg') or video file")->required();
  cmd->add_option("--output,-o", cli->output, "OpenCV YAML to write (also a one-camera rig file)")->required();
  cmd->add_option("--board", cli->board, "Inner corners COLSxROWS (13x9 squares -> 12x8)")->capture_default_str();
  cmd->add_option("--square-size", cli->square_size, "Square side in metres")->capture_default_str();
  cmd->add_flag("--fix-k3", cli->options.fix_k3, "Keep k3 = 0");
  cmd->add_flag("--zero-tangential", cli->options.zero_tangential, "Keep p1 = p2 = 0");
  cmd->add_option("--max-images", cli->options.max_images, "Views used at most")->capture_default_str();
  cmd->add_option("--min-images", cli->options.min_images, "Views needed")->capture_default_str();
  cmd->add_option("--outlier-factor", cli->options.outlier_factor,
                  "Reject views with RMS error > factor x median (0: keep all)")->capture_default_str();
  cmd->add_option("--video-candidates", cli->options.video_candidates, "Video frames searched at most")
      ->capture_default_str();
  cmd->add_option("--coverage-grid", cli->options.coverage_grid, "Coverage raster for picking views")
      ->capture_default_str();
  cmd->add_option("--camera-name", cli->options.camera_name, "Camera name in the rig")->capture_default_str();
  cmd->add_option("--errors-csv", cli->errors_csv, "Also write per-view errors (source,rms_px,rejected)");
  cmd->callback([cli] { RunIntrinsics(*cli); });
}

// ---- extrinsics ----------------------------------------------------------------------
struct ExtrinsicsCli {
  std::vector<std::string> intrinsics;
  std::string points, observations, output, tables_dir, toml;
  ExtrinsicsOptions options;
};

void PrintTables(const std::string& title, const std::vector<CameraError>& cameras,
                 const std::vector<PointError>& points) {
  std::printf("%sCalibration error per camera:\n%s\n3D reconstruction error on the control points:\n%s\n",
              title.c_str(), FormatCameraErrors(cameras).c_str(), FormatReconstructionErrors(points).c_str());
}

void RunExtrinsics(const ExtrinsicsCli& cli) {
  cli.options.Check();
  const Rig intrinsics = ReadRigs(cli.intrinsics);
  const ControlPoints points = ReadControlPoints(cli.points);
  const Observations observations = ReadObservations(cli.observations);
  Rig rig = SolveExtrinsics(intrinsics, points, observations, cli.options);
  SetVolumeFromPoints(rig, points);

  std::vector<PinholeProjection> models;
  for (const CameraModel& c : rig.cameras) models.emplace_back(c);
  ModelsByCamera by_camera;
  for (const PinholeProjection& m : models) by_camera[m.camera().name] = &m;
  const auto camera_errors = ComputeCameraErrors(by_camera, points, observations);
  const auto reconstruction = ComputeReconstructionErrors(by_camera, points, observations);
  PrintTables("", camera_errors, reconstruction);

  WriteRig(rig, cli.output);
  const std::string camera_csv = TablePath(cli.tables_dir, cli.output, "_camera_errors.csv");
  const std::string point_csv = TablePath(cli.tables_dir, cli.output, "_reconstruction_errors.csv");
  WriteTextFile(camera_csv, CameraErrorsCsv(camera_errors));
  WriteTextFile(point_csv, ReconstructionErrorsCsv(reconstruction));
  std::printf("wrote %s, %s, %s\n", cli.output.c_str(), camera_csv.c_str(), point_csv.c_str());
  if (!cli.toml.empty()) {
    double sum = 0;
    int n = 0;
    for (const CameraError& e : camera_errors) {
      sum += e.rms_px * e.rms_px * e.points;
      n += e.points;
    }
    WritePose2SimToml(rig, cli.toml, n > 0 ? std::sqrt(sum / n) : 0);
    std::printf("wrote %s\n", cli.toml.c_str());
  }
}

void AddExtrinsics(CLI::App& calib) {
  auto cli = std::make_shared<ExtrinsicsCli>();
  CLI::App* cmd = calib.add_subcommand("extrinsics", "Camera poses from control points (PnP) and the error tables");
  cmd->add_option("--intrinsics", cli->intrinsics, "Rig file(s) with the cameras' intrinsics (poses ignored)")
      ->required()->expected(1, -1);
  cmd->add_option("--points", cli->points, "Control points CSV: name,x,y,z (metres, volume frame)")->required();
  cmd->add_option("--observations", cli->observations, "Image positions CSV: camera,point,u,v (pixels)")->required();
  cmd->add_option("--output,-o", cli->output, "Rig file to write")->required();
  cmd->add_option("--tables-dir", cli->tables_dir, "Where the error CSVs go (default: beside --output)");
  cmd->add_option("--toml", cli->toml, "Also export the rig as Pose2Sim/anipose TOML");
  cmd->add_option("--min-points", cli->options.min_points_per_camera, "Control points a camera must see")
      ->capture_default_str();
  cmd->add_flag("!--no-refine", cli->options.refine_lm, "Skip the solvePnPRefineLM polish");
  cmd->callback([cli] { RunExtrinsics(*cli); });
}

// ---- underwater ----------------------------------------------------------------------
struct UnderwaterCli {
  std::vector<std::string> intrinsics;
  std::string points, observations, output_lavest, output_flatport, tables_dir, toml;
  bool fix_k3 = false;
  UnderwaterOptions options;
};

void RunUnderwater(UnderwaterCli& cli) {
  cli.options.fit.fit_k3 = !cli.fix_k3;
  cli.options.Check();
  if (cli.points.empty() != cli.observations.empty())
    throw OptionsError(cli.points.empty() ? "points" : "observations",
                       "--points and --observations go together (control points seen underwater)");
  const Rig air = ReadRigs(cli.intrinsics);
  const std::string source = cli.intrinsics.size() == 1 ? cli.intrinsics.front() : "intrinsics";
  std::optional<ControlPoints> points;
  std::optional<Observations> observations;
  if (!cli.points.empty()) {
    points = ReadControlPoints(cli.points);
    observations = ReadObservations(cli.observations);
  }
  UnderwaterResult r = CalibrateUnderwater(air, source, cli.options, points ? &*points : nullptr,
                                           observations ? &*observations : nullptr);
  const FlatPort& port = cli.options.port;
  std::printf("calib underwater: port at %.4g m, glass %.4g m (n %.4g), water n %.4g, air n %.4g; "
              "virtual centre z %.4g m\n",
              port.port_distance_m, port.glass_thickness_m, port.glass_index, port.water_index, port.air_index,
              port.VirtualCentreZ());
  std::printf("%-12s %10s %10s %10s %10s %10s   %s\n", "camera", "model", "fx", "fy", "k1", "k2", "fit to Snell");
  for (std::size_t i = 0; i < air.cameras.size(); ++i) {
    const Intrinsics& a = r.lavest.cameras[i].intrinsics;
    const Intrinsics& b = r.flatport.cameras[i].intrinsics;
    std::printf("%-12s %10s %10.2f %10.2f %10.5f %10.5f\n", air.cameras[i].name.c_str(), "lavest", a.fx, a.fy, a.k1, a.k2);
    std::printf("%-12s %10s %10.2f %10.2f %10.5f %10.5f   RMS %.3f px, max %.3f px\n", "", "flatport", b.fx, b.fy,
                b.k1, b.k2, r.fits[i].rms_px, r.fits[i].max_px);
  }
  if (points) {
    SetVolumeFromPoints(r.lavest, *points);
    SetVolumeFromPoints(r.flatport, *points);
    for (const ModelReport& report : r.reports) {
      PrintTables(fmt::format("\n== model {} ==\n", report.model), report.camera_errors, report.reconstruction);
      const std::string base = TablePath(cli.tables_dir, cli.output_flatport, "");
      WriteTextFile(base + "_" + report.model + "_camera_errors.csv", CameraErrorsCsv(report.camera_errors));
      WriteTextFile(base + "_" + report.model + "_reconstruction_errors.csv",
                    ReconstructionErrorsCsv(report.reconstruction));
    }
    std::printf("\n3D reconstruction error by model:\n%s", FormatModelComparison(r.reports).c_str());
  }
  WriteRig(r.lavest, cli.output_lavest);
  WriteRig(r.flatport, cli.output_flatport);
  std::printf("wrote %s (model a), %s (model b)\n", cli.output_lavest.c_str(), cli.output_flatport.c_str());
  if (!cli.toml.empty()) {
    WritePose2SimToml(r.flatport, cli.toml);
    std::printf("wrote %s (model b)\n", cli.toml.c_str());
  }
}

void AddUnderwater(CLI::App& calib) {
  auto cli = std::make_shared<UnderwaterCli>();
  CLI::App* cmd = calib.add_subcommand(
      "underwater", "In-air -> underwater intrinsics: Lavest scaling (a) and flat-port refraction fit (b)");
  FlatPort& port = cli->options.port;
  FlatPortFitOptions& fit = cli->options.fit;
  cmd->add_option("--intrinsics", cli->intrinsics, "Rig file(s) with in-air intrinsics")->required()->expected(1, -1);
  cmd->add_option("--output-lavest", cli->output_lavest, "Rig file for model (a)")->required();
  cmd->add_option("--output-flatport", cli->output_flatport, "Rig file for model (b)")->required();
  cmd->add_option("--points", cli->points, "Control points CSV name,x,y,z: also solve poses and compare models");
  cmd->add_option("--observations", cli->observations, "Underwater image positions CSV camera,point,u,v");
  cmd->add_option("--tables-dir", cli->tables_dir, "Where the error CSVs go (default: beside --output-flatport)");
  cmd->add_option("--toml", cli->toml, "Also export model (b) as Pose2Sim/anipose TOML");
  cmd->add_option("--port-distance", port.port_distance_m, "Centre of projection to inner port surface, m")
      ->capture_default_str();
  cmd->add_option("--glass-thickness", port.glass_thickness_m, "Port thickness, m")->capture_default_str();
  cmd->add_option("--glass-index", port.glass_index, "Refractive index of the port")->capture_default_str();
  cmd->add_option("--water-index", port.water_index, "Refractive index of the water")->capture_default_str();
  cmd->add_option("--air-index", port.air_index, "Refractive index inside the housing")->capture_default_str();
  cmd->add_option("--fit-depth-min", fit.depth_min_m, "Nearest camera-frame depth of the volume, m")
      ->capture_default_str();
  cmd->add_option("--fit-depth-max", fit.depth_max_m, "Farthest camera-frame depth of the volume, m")
      ->capture_default_str();
  cmd->add_option("--fit-grid", fit.grid, "Image samples per side for the fit")->capture_default_str();
  cmd->add_flag("--fix-k3", cli->fix_k3, "Model (b): keep k3 = 0");
  cmd->add_option("--min-points", cli->options.extrinsics.min_points_per_camera, "Control points a camera must see")
      ->capture_default_str();
  cmd->callback([cli] { RunUnderwater(*cli); });
}

// ---- export-toml ---------------------------------------------------------------------
void AddExportToml(CLI::App& calib) {
  struct Cli {
    std::string rig, output;
    double error = 0;
  };
  auto cli = std::make_shared<Cli>();
  CLI::App* cmd = calib.add_subcommand("export-toml", "Rig file -> Pose2Sim Calib.toml / anipose calibration.toml");
  cmd->add_option("--rig", cli->rig, "Rig file to export")->required();
  cmd->add_option("--output,-o", cli->output, "TOML file to write")->required();
  cmd->add_option("--error", cli->error, "Reprojection error (px) for [metadata] error")->capture_default_str();
  cmd->callback([cli] {
    const Rig rig = ReadRigs({cli->rig});
    WritePose2SimToml(rig, cli->output, cli->error);
    std::printf("wrote %s (%zu cameras)\n", cli->output.c_str(), rig.cameras.size());
  });
}

}  // namespace
}  // namespace calib

void RegisterCalibCommands(CLI::App& app) {
  CLI::App* calib = app.add_subcommand("calib", "Camera calibration: intrinsics, extrinsics, underwater, TOML export");
  calib->require_subcommand(1);
  calib::AddIntrinsics(*calib);
  calib::AddExtrinsics(*calib);
  calib::AddUnderwater(*calib);
  calib::AddExportToml(*calib);
}

}  // namespace swimcap::processing

// CLI of the kinematics stage: `swimcap-process kinematics` and `swimcap-process compare`.
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "processing/io/input_error.h"
#include "processing/kinematics/kinematics_stage.h"

namespace swimcap::processing {
namespace kinematics {
namespace {

void RunKinematics(const KinematicsStageOptions& o) {
  const KinematicsStageSummary s = RunKinematicsStage(o, stderr);
  std::printf("kinematics: %d frames, %d joints -> %s (joints.trc, joints.csv, velocities.csv, angles.csv, phases.csv%s)",
              s.frames, s.joints, o.out_dir.c_str(), o.reference_path.empty() ? "" : ", comparison.csv");
  if (s.overall_rmse >= 0) std::printf("; joint-centre RMSE vs reference %.1f mm", 1e3 * s.overall_rmse);
  std::printf("\n");
}

struct CompareCli {
  std::string ours, reference, out;
  std::int64_t offset_ns = 0;
};

void RunCompare(const CompareCli& cli) {
  const auto ours = ReadReferenceTrajectories(cli.ours);
  auto reference = ReadReferenceTrajectories(cli.reference);
  for (auto& t : reference.times) t -= Duration(cli.offset_ns);
  std::vector<::swimcap::kinematics::Trajectory> kept;
  for (auto& t : reference.trajectories) {
    for (const auto& o : ours.trajectories) {
      if (o.name == t.name) {
        kept.push_back(std::move(t));
        break;
      }
    }
  }
  if (kept.empty()) throw InputError(cli.reference, "", "no trajectory name in common with " + cli.ours);
  reference.trajectories = std::move(kept);
  const auto rows = ::swimcap::kinematics::Compare(ours, reference);
  std::printf("%-18s %7s | %-26s | %-26s | %-26s | %8s\n", "trajectory", "samples", "RMSD x y z (mm)",
              "SD x y z (mm)", "max |diff| x y z (mm)", "3D (mm)");
  for (const auto& r : rows) {
    std::printf("%-18s %7d | %8.1f %8.1f %8.1f | %8.1f %8.1f %8.1f | %8.1f %8.1f %8.1f | %8.1f\n", r.name.c_str(),
                r.samples, 1e3 * r.rmsd[0], 1e3 * r.rmsd[1], 1e3 * r.rmsd[2], 1e3 * r.sd[0], 1e3 * r.sd[1],
                1e3 * r.sd[2], 1e3 * r.max_abs[0], 1e3 * r.max_abs[1], 1e3 * r.max_abs[2], 1e3 * r.rmsd_3d);
  }
  if (!cli.out.empty()) {
    const double overall = WriteComparisonCsv(rows, cli.out);
    std::printf("overall 3D RMSD %.1f mm -> %s\n", 1e3 * overall, cli.out.c_str());
  }
}

}  // namespace
}  // namespace kinematics

void RegisterKinematicsCommands(CLI::App& app) {
  auto o = std::make_shared<kinematics::KinematicsStageOptions>();
  CLI::App* cmd = app.add_subcommand("kinematics", "Joint-centre trajectories (.trc, CSV), velocities, Grood & Suntay "
                                                   "joint angles, stroke phases and the error against a reference");
  cmd->add_option("--track", o->track_dir, "Track stage output folder (model.json, poses.csv)")->required();
  cmd->add_option("--out,-o", o->out_dir, "Output folder")->required();
  cmd->add_option("--frame-times", o->frame_times_csv,
                  "CSV with frame (or set) and time_ns (instant_ns, scene_time_ns) columns, e.g. the timing stage's "
                  "sets or the sim's fields.csv");
  cmd->add_option("--rate", o->rate_hz, "Frame rate (Hz) when there is no --frame-times");
  cmd->add_option("--cutoff", o->cutoff_hz, "Butterworth cutoff for velocities, Hz (0 = first differences)")
      ->capture_default_str();
  cmd->add_option("--reference", o->reference_path, "Reference joint trajectories: .trc or the sim's poses.csv");
  cmd->add_option("--reference-offset-ns", o->reference_offset_ns, "Reference time minus frame time, ns")
      ->capture_default_str();
  cmd->callback([o] { kinematics::RunKinematics(*o); });
}

void RegisterCompareCommands(CLI::App& app) {
  auto cli = std::make_shared<kinematics::CompareCli>();
  CLI::App* cmd = app.add_subcommand("compare", "RMSD, SD and max difference per trajectory and axis of our "
                                                "trajectories against reference ones (manual digitizing, markers)");
  cmd->add_option("--ours", cli->ours, "Our trajectories: .trc (kinematics joints.trc) or time_ns,joint,x,y,z CSV")
      ->required();
  cmd->add_option("--reference", cli->reference, "Reference trajectories: .trc or time_ns,joint,x,y,z CSV")->required();
  cmd->add_option("--offset-ns", cli->offset_ns, "Reference time minus our time, ns")->capture_default_str();
  cmd->add_option("--out,-o", cli->out, "Also write the table as CSV (mm, last row overall)");
  cmd->callback([cli] { kinematics::RunCompare(*cli); });
}

}  // namespace swimcap::processing

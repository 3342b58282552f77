// CLI of the model stage: `swimcap-process model fit`.
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/body/joints_file.h"
#include "common/body/ply.h"
#include "processing/io/input_error.h"
#include "processing/model/model_fit.h"

namespace swimcap::processing {
namespace model {
namespace {

struct FitCli {
  std::string hull_path, out_path;
  ModelFitOptions options;
};

void RunFit(const FitCli& cli) {
  cli.options.Check();
  Result<body::Mesh> hull = body::ReadPlyFile(cli.hull_path);
  if (!hull) throw InputError(cli.hull_path, "", hull.error().message);
  const ModelFitResult fit = FitHumanoidToHull(*hull, cli.options, cli.hull_path);
  const body::BodyModel fitted = FittedModel(fit);
  const Status written = body::WriteJointsFile(fitted, cli.out_path);
  if (!written) throw InputError(cli.out_path, "", written.error().message);
  const body::HumanoidOptions& b = fit.body;
  std::printf("model fit: %s (%d hull points, %d model samples, %d iterations) -> %s\n", cli.hull_path.c_str(),
              fit.hull_points, fit.model_samples, fit.iterations, cli.out_path.c_str());
  std::printf("  height %.3f m%s, girth %.3f\n", b.height, cli.options.height > 0 ? " (given)" : "", b.girth);
  std::printf("  upper arm %.3f, forearm %.3f, hand %.3f, thigh %.3f, shank %.3f, foot %.3f m\n", b.upper_arm_length,
              b.forearm_length, b.hand_length, b.thigh_length, b.shank_length, b.foot_length);
  std::printf("  shoulder width %.3f, hip width %.3f m; pose: arms abducted %.1f deg, legs %.1f deg\n",
              b.shoulder_width, b.hip_width, fit.pose.arm_abduction * 57.29577951308232,
              fit.pose.leg_abduction * 57.29577951308232);
  std::printf("  hull excess over the model: RMS %.1f mm; model outside the hull by > %.0f mm: %.1f%%\n",
              1e3 * fit.excess_rms, 1e3 * cli.options.outside_distance, 100 * fit.outside_fraction);
}

}  // namespace
}  // namespace model

void RegisterModelCommands(CLI::App& app) {
  CLI::App* model = app.add_subcommand("model", "Subject-specific body models");
  model->require_subcommand(1);
  auto cli = std::make_shared<model::FitCli>();
  CLI::App* fit = model->add_subcommand(
      "fit", "Fit the parametric humanoid's height, segment lengths, widths and girth to a static visual hull of the "
             "subject in a reference pose; writes a joints file for `track --model`");
  fit->add_option("--hull", cli->hull_path, "Static hull: the hull stage's frame_NNNNNN.points.ply or .ply mesh")
      ->required();
  fit->add_option("--out,-o", cli->out_path, "Joints file to write (JSON)")->required();
  fit->add_option("--height", cli->options.height, "Known standing height, m (0 = fitted)")->capture_default_str();
  fit->add_option("--pose", cli->options.pose, "Reference pose of the subject: t-pose or anatomical")
      ->capture_default_str();
  fit->add_option("--data-spacing", cli->options.data_spacing, "Hull points thinned to this grid, m")
      ->capture_default_str();
  fit->add_option("--iterations", cli->options.max_iterations, "Levenberg-Marquardt iterations per heading")
      ->capture_default_str();
  fit->callback([cli] { model::RunFit(*cli); });
}

}  // namespace swimcap::processing

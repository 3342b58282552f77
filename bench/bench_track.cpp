// Articulated ICP tracking speed on synthetic whole-body surface samples at hull density
// (10000 points/m^2, about a 1 cm voxel hull's surface; every segment's points, as a hull
// has them, thinned to a 1.5 cm grid as the track stage does): frames tracked per second
// for the swim chain and the full body, on 1 and 2 threads, with the accuracy reached.
// Baseline measured in the same run: one data-to-model nearest-neighbour pass of the same
// frames (the least any ICP must do per iteration); the ratio is fit time / baseline time
// per frame. Goals (issue 9): >= 20 frames/s swim chain, >= 5 full body on 2 threads.
#include <chrono>
#include <cmath>
#include <cstdio>

#include "common/body/motion.h"
#include "common/body/surface.h"
#include "processing/track/tracker.h"

using namespace swimcap;

namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void Run(const char* label, const body::Motion& motion, const track::Chain& chain, int threads) {
  const auto& model = motion.model();
  const track::TrackModel track_model = track::BuildTrackModel(model);
  track::IcpOptions options;
  options.threads = threads;
  const track::ArticulatedIcp icp(track_model, chain, options);
  std::vector<track::PointSet> frames;
  std::vector<body::BodyPose> truth;
  const int count = 25;
  for (int f = 0; f < count; ++f) {
    truth.push_back(motion.PoseAt(Milliseconds(20 * f)));
    body::SurfaceSamplingOptions sampling;
    sampling.points_per_square_metre = 10000;
    sampling.seed = 500 + f;
    track::PointSet data;
    for (const auto& s : body::SampleSurface(body::Pose(model, truth.back()), sampling)) {
      data.points_in_world.push_back(s.point_in_world);
      data.normals_in_world.push_back(s.normal_in_world);
    }
    frames.push_back(track::SubsampleGrid(data, 0.015));
  }
  // Baseline: one nearest-neighbour pass (fit with a single iteration of data-to-model
  // matching and one LM step).
  track::IcpOptions one = options;
  one.max_iterations = 1;
  one.lm_steps_per_iteration = 1;
  one.matching = track::Matching::kDataToModel;
  const track::ArticulatedIcp single(track_model, chain, one);
  const double b0 = Now();
  for (int f = 0; f < count; ++f) single.Fit(frames[f], truth[f]);
  const double baseline = (Now() - b0) / count;
  const double t0 = Now();
  const auto fits = track::TrackSequence(icp, frames, truth[0]);
  const double per_frame = (Now() - t0) / count;
  double worst = 0, sum = 0, iterations = 0;
  int n = 0;
  for (int f = 0; f < count; ++f) {
    iterations += fits[f].iterations;
    for (std::size_t s = 0; s < model.segments.size(); ++s) {
      if (!chain.active[s]) continue;
      const double e = (fits[f].pose.world_from_segment[s].translation - truth[f].world_from_segment[s].translation).norm();
      worst = std::max(worst, e);
      sum += e * e;
      ++n;
    }
  }
  std::printf("%-10s threads %d: %6.1f frames/s  (%.1f x one matching pass)  joint RMSE %.2f mm, max %.2f mm, "
              "%zu points, %.1f iterations\n",
              label, threads, 1.0 / per_frame, per_frame / baseline, 1e3 * std::sqrt(sum / n), 1e3 * worst,
              frames[0].points_in_world.size(), iterations / count);
}

}  // namespace

int main() {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // figures appear as they are measured
  body::FrontCrawlMotion swim;
  body::GaitMotion gait;
  for (int threads : {1, 2}) {
    Run("swim arm", swim, track::Chain::SwimArm(swim.model()), threads);
    Run("full body", gait, track::Chain::FullBody(gait.model()), threads);
  }
  return 0;
}

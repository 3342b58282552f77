// `swimcap-process model fit`: the parametric humanoid's scale parameters (height,
// segment lengths, shoulder and hip width, girth) fitted to a static visual hull of the
// subject standing in a reference pose, written as a subject-specific joints file for
// `swimcap-process track --model` (docs/processing.md "model fit").
//
// The hull over-approximates the body (a visual hull is the largest shape consistent with
// the silhouettes), so the fit is one-sided: with h a hull surface point and d(h) the
// signed distance of h to the model's surface (positive outside the model), and s(m) the
// signed distance of a model surface sample m to the hull's surface (positive outside
// the hull; the plane of the nearest hull point), the true body has d >= 0 and s <= 0
// everywhere. Residuals on the impossible side (model outside the hull) have weight 1;
// on the expected side (hull excess) a small weight and a Huber cap, so the excess pulls
// the model out until it touches the tight parts of the hull but cannot inflate it.
// Solver: the Levenberg-Marquardt of processing/calib (central differences; 16 unknowns:
// 10 body parameters, the pelvis position and heading, arm and leg abduction of the pose).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/body/body_model.h"
#include "common/body/humanoid.h"
#include "common/body/mesh.h"
#include "common/camera.h"

namespace swimcap::processing::model {

/// Reference poses a subject stands in for the static trial.
/// "t-pose": upright, arms abducted 90 deg (horizontal, palms forward), legs abducted
///           8 deg; "anatomical": the rest posture (arms hanging, palms forward).
std::vector<std::string> ReferencePoseNames();

struct ReferencePose {
  double arm_abduction = 0;  ///< both shoulders, rad (clinical adduction = -this)
  double leg_abduction = 0;  ///< both hips, rad
};
/// Throws OptionsError("pose", ...) naming the accepted poses for an unknown name.
ReferencePose ReferencePoseByName(const std::string& name);
/// The posture of `model` standing in `pose` with world_from_pelvis.
body::Posture ReferencePosture(const body::BodyModel& model, const ReferencePose& pose,
                               const Rigid3& world_from_pelvis);

struct ModelFitOptions {
  std::string pose = "t-pose";  ///< reference pose of the hull (ReferencePoseNames)
  double height = 0;            ///< known standing height, m (fixed in the fit); 0 = fitted
  double data_spacing = 0.015;  ///< hull points thinned to one per cell of this grid, m, > 0
  /// Weight of residuals on the expected side (hull excess; model inside the hull)
  /// relative to the impossible side, (0, 1].
  double excess_weight = 0.05;
  double excess_cap = 0.02;  ///< Huber threshold of the excess residuals, m, > 0
  int max_iterations = 60;   ///< LM iterations per heading tried, >= 1
  /// Wrong-pose check: the fit is refused when more than this fraction of the fitted
  /// model's surface lies more than `outside_distance` outside the hull ...
  double max_outside_fraction = 0.05;
  double outside_distance = 0.03;  ///< m
  void Check() const;              ///< throws OptionsError naming the option
};

struct ModelFitResult {
  body::HumanoidOptions body;  ///< every length explicit (no 0 = derived)
  Rigid3 world_from_pelvis;
  ReferencePose pose;                ///< the fitted arm and leg abduction
  int hull_points = 0;               ///< after thinning
  int model_samples = 0;             ///< model surface samples used (not buried)
  double excess_rms = 0;             ///< RMS of d(h) over hull points with d > 0, m
  double outside_fraction = 0;       ///< of model samples > outside_distance outside the hull
  int iterations = 0;
};

/// Fits the humanoid to hull surface points (`hull.vertices` with `hull.normals`; a mesh
/// without normals gets them from its triangles). `source` names the hull in errors.
/// Throws InputError(source, ...) for an empty hull, missing normals, a hull too small
/// for a person, or a fit that leaves the model outside the hull (the subject is not in
/// `options.pose`).
ModelFitResult FitHumanoidToHull(const body::Mesh& hull, const ModelFitOptions& options, const std::string& source);

/// The fitted model (BuildHumanoid of result.body).
body::BodyModel FittedModel(const ModelFitResult& result);

}  // namespace swimcap::processing::model

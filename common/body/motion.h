// Motions with known ground truth: pure functions of continuous time (int64 ns), so
// every video field can be posed at its own instant, and the same t always gives the
// same pose. A Motion owns its body model.
//
//   FrontCrawlMotion swim({.stroke_period = Milliseconds(1400)});
//   BodyPose pose = swim.PoseAt(field_time - take_start);
//   PosedPrimitives solid = Pose(swim.model(), pose);
//
// Ground truth per instant: PostureAt (root pose + joint rotations), PoseAt (world pose
// of every segment), JointAnglesAt (clinical angles; Grood & Suntay flexion recovers the
// flexion entry exactly, see body_model.h), PhaseAt (named phase of the cycle).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/body/body_model.h"
#include "common/body/humanoid.h"
#include "common/result.h"
#include "common/time.h"

namespace swimcap::body {

struct MotionPhase {
  std::string name;           ///< e.g. "downsweep", "mid_swing"
  double cycle_fraction = 0;  ///< position within the cycle, [0, 1)
  std::int64_t cycle = 0;     ///< which cycle (floor(t / period)), may be negative
};

class Motion {
 public:
  virtual ~Motion() = default;
  virtual const BodyModel& model() const = 0;
  /// "front_crawl" or "gait".
  virtual std::string name() const = 0;
  /// Duration of one cycle (both arms for the crawl, one stride for gait).
  virtual Duration period() const = 0;
  virtual Posture PostureAt(Duration t) const = 0;
  virtual MotionPhase PhaseAt(Duration t) const = 0;
  /// Clinical angles of every joint (index = segment; the root's entry is zero).
  virtual std::vector<ClinicalAngles> JointAnglesAt(Duration t) const;
  /// World pose of every segment: ForwardKinematics(model(), PostureAt(t)).
  BodyPose PoseAt(Duration t) const;
};

/// Position within a cycle of `period`: fraction in [0, 1) and cycle index, exact in
/// integer nanoseconds (also for negative t).
MotionPhase CyclePosition(Duration t, Duration period);

// ---------------------------------------------------------------------------------------
// Front crawl. The right arm's cycle (fraction u of the period) starts at hand entry:
//   entry_glide [0, 0.16)  downsweep [0.16, 0.38)  insweep [0.38, 0.55)
//   upsweep [0.55, 0.70)   recovery [0.70, 1)  (exit, then over the water)
// The left arm does the same half a period later. The hand path is prescribed for the
// wrist centre in a swimmer frame that travels with the pelvis but does not roll, and the
// arm follows it by exact two-link inverse kinematics (elbow swivel, forearm pronation
// and wrist flexion are prescribed curves). With the default body (arm reach 0.598 m)
// the wrist moves 0.40 m outward and 0.26 m down during the downsweep; the path scales
// with the arm reach for other bodies. Torso roll peaks at the insweep of each arm.
struct FrontCrawlOptions {
  HumanoidOptions body{};                       ///< the swimmer (default 1.80 m)
  Duration stroke_period = Milliseconds(1400);  ///< one cycle of both arms, 0.8 - 3 s
  double forward_speed = 0.25;  ///< m/s along world +x; 0 holds the swimmer in place
  /// Pelvis origin at t = 0, world metres (water surface is z = 0; the body centre line
  /// is horizontal at this depth).
  Eigen::Vector3d pelvis_start_in_world = Eigen::Vector3d(0, 0, -0.15);
  double torso_roll_deg = 40;          ///< peak roll of the shoulders about the heading, 0 - 70
  double pelvis_roll_fraction = 0.6;   ///< pelvis roll as a fraction of torso roll, 0 - 1
  int kicks_per_cycle = 6;             ///< flutter kick beats (both legs) per cycle, even, 0 - 12
  double kick_hip_amplitude_deg = 10;  ///< hip flexion amplitude of the kick, 0 - 30

  Status Check() const;
};

class FrontCrawlMotion final : public Motion {
 public:
  /// Throws ErrorException when options.Check() fails.
  explicit FrontCrawlMotion(const FrontCrawlOptions& options = {});
  const BodyModel& model() const override { return model_; }
  std::string name() const override { return "front_crawl"; }
  Duration period() const override { return options_.stroke_period; }
  Posture PostureAt(Duration t) const override;
  MotionPhase PhaseAt(Duration t) const override;  ///< the right arm's phase
  /// Phase of either arm ("entry_glide", "downsweep", ...).
  MotionPhase ArmPhaseAt(Duration t, bool right) const;

  /// The prescribed wrist centre in the world (what the arm IK reaches; ground truth for
  /// hand-path tests).
  Eigen::Vector3d WristTargetInWorld(Duration t, bool right) const;
  /// Fraction boundaries of the right arm's phases within the cycle.
  static constexpr double kDownsweepStart = 0.16;
  static constexpr double kInsweepStart = 0.38;
  static constexpr double kUpsweepStart = 0.55;
  static constexpr double kRecoveryStart = 0.70;

  const FrontCrawlOptions& options() const { return options_; }

 private:
  FrontCrawlOptions options_;
  BodyModel model_;
  double reach_scale_ = 1;
};

// ---------------------------------------------------------------------------------------
// Walking gait along world +x. The cycle starts at right heel strike; the left leg runs
// half a cycle later. Right-leg phases (Perry):
//   loading_response [0, 0.12)  mid_stance [0.12, 0.31)  terminal_stance [0.31, 0.50)
//   pre_swing [0.50, 0.62)  initial_swing [0.62, 0.75)  mid_swing [0.75, 0.87)
//   terminal_swing [0.87, 1)
// Sagittal curves after normative adult data (Winter; Perry & Burnfield): knee ~3 deg at
// heel strike, ~18 deg loading-response peak, ~62 deg swing peak; hip +30 .. -10 deg;
// ankle dorsiflexion +10 .. plantarflexion -15 deg. The pelvis height follows the feet so
// the lowest sole point touches the floor (z = 0) at every instant; the walking speed is
// chosen from the leg geometry so the stance foot does not slide on average.
struct GaitOptions {
  HumanoidOptions body{};                ///< the walker (default 1.80 m)
  Duration period = Milliseconds(1100);  ///< one stride, 0.7 - 2 s
  /// Floor point under the pelvis at t = 0, world metres (floor is z = 0).
  Eigen::Vector3d start_on_floor = Eigen::Vector3d::Zero();
  double speed = 0;  ///< m/s along +x; 0 = derived from the leg geometry (no foot slide)

  Status Check() const;
};

class GaitMotion final : public Motion {
 public:
  /// Throws ErrorException when options.Check() fails.
  explicit GaitMotion(const GaitOptions& options = {});
  const BodyModel& model() const override { return model_; }
  std::string name() const override { return "gait"; }
  Duration period() const override { return options_.period; }
  Posture PostureAt(Duration t) const override;
  MotionPhase PhaseAt(Duration t) const override;  ///< the right leg's phase
  /// The generating curves themselves (exact ground truth, not re-derived).
  std::vector<ClinicalAngles> JointAnglesAt(Duration t) const override;
  double speed() const { return speed_; }  ///< walking speed actually used, m/s

 private:
  Posture PostureAtHeight(Duration t, double pelvis_height) const;
  GaitOptions options_;
  BodyModel model_;
  double speed_ = 0;
};

/// "front_crawl" or "gait" with default options for `body`.
Result<std::unique_ptr<Motion>> MakeMotion(const std::string& name,
                                           const HumanoidOptions& body = {});

}  // namespace swimcap::body

// swimcap-body-export: writes the humanoid of a motion at one instant as a labelled PLY
// mesh, its joints file, and optionally surface samples (PLY point cloud with normals and
// labels) — the tracking model and test data for processing, and a way to look at the
// sim's body in any mesh viewer.
//
//   swimcap-body-export --motion front_crawl --time-ms 350 --mesh crawl.ply --joints crawl.json
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "common/body/joints_file.h"
#include "common/body/motion.h"
#include "common/body/ply.h"
#include "common/body/surface.h"

namespace body = swimcap::body;

int main(int argc, char** argv) {
  CLI::App app{
      "Export the swimcap humanoid (mesh with segment labels, joints file, surface samples)"};
  std::string motion_name = "rest";
  std::int64_t time_ms = 0;
  double height = 1.80;
  std::string mesh_path, joints_path, samples_path;
  bool ascii = false;
  int slices = 24, rings = 6;
  double density = 10000;
  app.add_option("--motion", motion_name, "rest (standing), front_crawl or gait")
      ->capture_default_str();
  app.add_option("--time-ms", time_ms, "motion time in milliseconds")->capture_default_str();
  app.add_option("--height", height, "standing height in metres")->capture_default_str();
  app.add_option("--mesh", mesh_path, "write the triangle mesh (PLY) here");
  app.add_option("--joints", joints_path, "write the joints file (JSON) here");
  app.add_option("--samples", samples_path, "write surface samples (PLY points) here");
  app.add_option("--density", density, "surface samples per square metre")->capture_default_str();
  app.add_option("--slices", slices, "mesh vertices around each ring")->capture_default_str();
  app.add_option("--rings", rings, "mesh rings per hemisphere")->capture_default_str();
  app.add_flag("--ascii", ascii, "write ASCII PLY instead of binary little-endian");
  CLI11_PARSE(app, argc, argv);
  if (mesh_path.empty() && joints_path.empty() && samples_path.empty()) {
    std::fprintf(stderr,
                 "swimcap-body-export: nothing to do (give --mesh, --joints or --samples)\n");
    return 2;
  }

  body::BodyModel model;
  body::BodyPose pose;
  const body::HumanoidOptions options{.height = height};
  if (motion_name == "rest") {
    auto built = body::BuildHumanoid(options);
    if (!built) {
      std::fprintf(stderr, "swimcap-body-export: %s\n", built.error().message.c_str());
      return 2;
    }
    model = *built;
    pose = body::ForwardKinematics(
        model, body::Posture::Rest(model, {body::UprightFacingX(),
                                           Eigen::Vector3d(0, 0, model.standing_root_height)}));
  } else {
    auto motion = body::MakeMotion(motion_name, options);
    if (!motion) {
      std::fprintf(stderr, "swimcap-body-export: %s\n", motion.error().message.c_str());
      return 2;
    }
    model = (*motion)->model();
    pose = (*motion)->PoseAt(swimcap::Milliseconds(time_ms));
  }
  const body::PlyEncoding encoding =
      ascii ? body::PlyEncoding::kAscii : body::PlyEncoding::kBinaryLittleEndian;
  if (!mesh_path.empty()) {
    const body::Mesh mesh = body::BodyMesh(model, pose, {.slices = slices, .rings = rings});
    if (auto status = body::WritePlyFile(mesh, mesh_path, encoding); !status) {
      std::fprintf(stderr, "swimcap-body-export: %s\n", status.error().message.c_str());
      return 1;
    }
  }
  if (!joints_path.empty()) {
    if (auto status = body::WriteJointsFile(model, joints_path); !status) {
      std::fprintf(stderr, "swimcap-body-export: %s\n", status.error().message.c_str());
      return 1;
    }
  }
  if (!samples_path.empty()) {
    body::Mesh points;
    for (const body::SurfaceSample& s :
         body::SampleSurface(body::Pose(model, pose), {.points_per_square_metre = density})) {
      points.vertices.push_back(s.point_in_world);
      points.normals.push_back(s.normal_in_world);
      points.segments.push_back(s.segment);
    }
    if (auto status = body::WritePlyFile(points, samples_path, encoding); !status) {
      std::fprintf(stderr, "swimcap-body-export: %s\n", status.error().message.c_str());
      return 1;
    }
  }
  return 0;
}

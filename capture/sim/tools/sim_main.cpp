// swimcap-sim: render a simulated take (frames + ground truth) offline, write the
// reference rig files. See docs/simulator.md.
//
//   swimcap-sim render --rig deploy/rigs/pool6.yaml --motion crawl --seconds 2 --out take/
//   swimcap-sim rig --layout pool6 --out deploy/rigs/pool6.yaml
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/sim/frame_renderer.h"
#include "capture/sim/rigs.h"
#include "capture/sim/sim_clock.h"
#include "capture/sim/world.h"

namespace fs = std::filesystem;
using namespace swimcap;
using namespace swimcap::sim;

namespace {

struct RenderArgs {
  std::string rig = "pool6";
  std::string scene;  // default from the rig
  std::string motion = "crawl";
  std::string format = "dv";
  std::string out;
  std::string cameras;  // comma list, default all
  double seconds = 2;
  int fps = 25;
  std::int64_t seed = 1;
  bool infrared = false;
  double noise_sigma = 1.0;
  int edge_samples = 4;
  int preview_every = 10;
  int threads = 2;
  double drift_ppm = 0;
  std::int64_t phase_ns = 0;
};

Result<Rig> LoadRig(const std::string& name) {
  for (const auto& builtin : BuiltinRigNames()) {
    if (name == builtin) return BuiltinRig(name);
  }
  return ReadRigFile(name);
}

const char* Extension(capture::PixelFormat pf) {
  switch (pf) {
    case capture::PixelFormat::kDv: return "dv";
    case capture::PixelFormat::kYuv420p: return "yuv";
    case capture::PixelFormat::kRgb24: return "rgb";
    case capture::PixelFormat::kMono8: return "gray";
    default: return "raw";
  }
}

void WriteRotationCsvRow(std::ofstream& f, std::int64_t t, const BoardPose& pose, const Scene& scene) {
  // Inner corners of the board: (squares - 1) per side, in row-major order from the board's
  // -x/-y corner, the points OpenCV's findChessboardCorners reports.
  const auto& o = scene.options();
  const double s = o.board_square_m;
  int id = 0;
  for (int j = 1; j < o.board_squares_y; ++j) {
    for (int i = 1; i < o.board_squares_x; ++i) {
      const Eigen::Vector3d in_board((i - 0.5 * o.board_squares_x) * s, (j - 0.5 * o.board_squares_y) * s, 0);
      const Eigen::Vector3d p = pose.centre_in_world + pose.world_from_board * in_board;
      f << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", t, id++, p.x(), p.y(), p.z());
    }
  }
}

int Render(const RenderArgs& args) {
  auto rig_result = LoadRig(args.rig);
  if (!rig_result) {
    fmt::print(stderr, "swimcap-sim: {}\n", rig_result.error().ToString());
    return 2;
  }
  Rig rig = std::move(*rig_result);
  if (!rig.volume) {
    fmt::print(stderr, "swimcap-sim: {}: the rig has no volume\n", args.rig);
    return 2;
  }
  if (!args.cameras.empty()) {
    std::set<std::string> wanted;
    std::stringstream ss(args.cameras);
    for (std::string name; std::getline(ss, name, ',');) {
      if (rig.Find(name) == nullptr) {
        fmt::print(stderr, "swimcap-sim: --cameras: '{}' is not in {}\n", name, args.rig);
        return 2;
      }
      wanted.insert(name);
    }
    std::erase_if(rig.cameras, [&](const CameraModel& c) { return wanted.count(c.name) == 0; });
  }
  auto pixel_format = capture::ParsePixelFormat(args.format);
  if (!pixel_format) {
    fmt::print(stderr, "swimcap-sim: --format: {}\n", pixel_format.error().message);
    return 2;
  }
  SceneOptions scene;
  const bool lab = rig.volume->min().z() >= 0;
  scene.kind = lab ? SceneKind::kLab : SceneKind::kPool;
  scene.underwater_backdrop = !lab;
  if (!args.scene.empty()) {
    auto kind = ParseSceneKind(args.scene);
    if (!kind) {
      fmt::print(stderr, "swimcap-sim: --scene: {}\n", kind.error().message);
      return 2;
    }
    scene.kind = *kind;
  }
  scene.infrared = args.infrared;
  scene.seed = static_cast<std::uint64_t>(args.seed);
  auto motion = MakeMotion(args.motion, *rig.volume);
  if (!motion) {
    fmt::print(stderr, "swimcap-sim: --motion: {}\n", motion.error().message);
    return 2;
  }
  const World world(scene, std::move(*motion), *rig.volume);
  const Duration period = FramePeriod(args.fps, 1);
  ClockFaults faults;
  faults.drift_ppm = args.drift_ppm;
  faults.start_phase = Duration(args.phase_ns);
  if (auto st = faults.Check(period); !st) {
    fmt::print(stderr, "swimcap-sim: {}\n", st.error().message);
    return 2;
  }
  const SimClock clock(MonotonicTime::FromNs(0), period, faults);
  const auto frames = static_cast<std::int64_t>(std::llround(args.seconds * args.fps));
  const fs::path out = args.out;
  std::error_code ec;
  fs::create_directories(out / "silhouettes", ec);
  if (ec) {
    fmt::print(stderr, "swimcap-sim: cannot create {}: {}\n", out.string(), ec.message());
    return 1;
  }
  if (auto st = WriteRigFile(rig, (out / "rig.yaml").string()); !st) {
    fmt::print(stderr, "swimcap-sim: {}\n", st.error().ToString());
    return 1;
  }

  FrameRenderOptions options;
  options.pixel_format = *pixel_format;
  const bool pal = rig.cameras.front().intrinsics.width == 720 && rig.cameras.front().intrinsics.height == 576;
  options.field_order = pal || *pixel_format == capture::PixelFormat::kDv ? capture::FieldOrder::kBottomFirst
                                                                           : capture::FieldOrder::kProgressive;
  options.noise_sigma = args.noise_sigma;
  options.seed = static_cast<std::uint64_t>(args.seed);
  options.render.edge_samples = args.edge_samples;
  const bool interlaced = options.field_order != capture::FieldOrder::kProgressive;

  // Ground truth tables shared by the cameras (field instants are the same for every
  // camera of an offline render: one clock).
  std::ofstream fields(out / "fields.csv");
  fields << "camera,frame,field,frame_row_offset,scene_time_ns\n";
  std::mutex csv_mutex;
  std::map<std::string, cv::Mat> sheet_tiles;
  const std::int64_t sheet_frame = frames / 2;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::uint64_t total_pixels = 0, total_edges = 0;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (std::size_t ci = next++; ci < rig.cameras.size() && !failed; ci = next++) {
      const CameraModel& camera = rig.cameras[ci];
      auto renderer = FrameRenderer::Create(&world, camera, options);
      if (!renderer) {
        fmt::print(stderr, "swimcap-sim: {}\n", renderer.error().message);
        failed = true;
        return;
      }
      fs::create_directories(out / "silhouettes" / camera.name);
      if (args.preview_every > 0) fs::create_directories(out / "preview" / camera.name);
      std::ofstream video(out / fmt::format("{}.{}", camera.name, Extension(*pixel_format)), std::ios::binary);
      for (std::int64_t k = 0; k < frames; ++k) {
        auto frame = (*renderer)->Render(k, clock.SceneTime(k), period / 2);
        if (!frame) {
          fmt::print(stderr, "swimcap-sim: {}: frame {}: {}\n", camera.name, k, frame.error().message);
          failed = true;
          return;
        }
        video.write(reinterpret_cast<const char*>(frame->payload.data()),
                    static_cast<std::streamsize>(frame->payload.size()));
        cv::imwrite((out / "silhouettes" / camera.name / fmt::format("frame_{:06}.png", k)).string(), frame->silhouette);
        cv::Mat bgr;
        cv::cvtColor(frame->rgb, bgr, cv::COLOR_RGB2BGR);
        if (args.preview_every > 0 && k % args.preview_every == 0) {
          cv::imwrite((out / "preview" / camera.name / fmt::format("frame_{:06}.png", k)).string(), bgr);
        }
        std::lock_guard lock(csv_mutex);
        total_pixels += frame->stats.pixels;
        total_edges += frame->stats.edge_pixels;
        if (interlaced) {
          const bool bottom_first = options.field_order == capture::FieldOrder::kBottomFirst;
          fields << fmt::format("{},{},{},{},{}\n", camera.name, k, bottom_first ? "bottom" : "top",
                                bottom_first ? 1 : 0, frame->first_field_time.count());
          fields << fmt::format("{},{},{},{},{}\n", camera.name, k, bottom_first ? "top" : "bottom",
                                bottom_first ? 0 : 1, frame->second_field_time.count());
        } else {
          fields << fmt::format("{},{},frame,0,{}\n", camera.name, k, frame->first_field_time.count());
        }
        if (k == sheet_frame) {
          cv::Mat tile;
          cv::resize(bgr, tile, cv::Size(bgr.cols / 2, bgr.rows / 2), 0, 0, cv::INTER_AREA);
          cv::putText(tile, camera.name, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 2);
          sheet_tiles[camera.name] = tile;
        }
      }
      if (!video) {
        fmt::print(stderr, "swimcap-sim: writing {} failed\n", camera.name);
        failed = true;
      }
      fmt::print("swimcap-sim: {}: {} frames\n", camera.name, frames);
    }
  };
  std::vector<std::thread> pool;
  for (int i = 0; i < std::max(1, args.threads); ++i) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (failed) return 1;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // Poses / joint centres at every distinct field instant.
  std::set<std::int64_t> instants;
  for (std::int64_t k = 0; k < frames; ++k) {
    instants.insert(clock.SceneTime(k).count());
    if (interlaced) instants.insert((clock.SceneTime(k) + period / 2).count());
  }
  std::ofstream poses(out / "poses.csv");
  poses << "scene_time_ns,joint,x,y,z\n";
  std::ofstream segments(out / "segments.csv");
  segments << "scene_time_ns,segment,rx,ry,rz,tx,ty,tz\n";
  std::ofstream corners;
  if (scene.kind == SceneKind::kCalibration) {
    corners.open(out / "board_corners.csv");
    corners << "scene_time_ns,corner,x,y,z\n";
  }
  for (std::int64_t t : instants) {
    const WorldState state = world.StateAt(Duration(t));
    for (const auto& j : world.motion().Joints(Duration(t))) {
      poses << fmt::format("{},{},{:.9f},{:.9f},{:.9f}\n", t, j.name, j.point_in_world.x(), j.point_in_world.y(),
                           j.point_in_world.z());
    }
    for (const auto& seg : world.motion().Segments(Duration(t))) {
      const Eigen::Vector3d r = seg.world_from_segment.RotationVector();
      const Eigen::Vector3d& p = seg.world_from_segment.translation;
      segments << fmt::format("{},{},{:.12f},{:.12f},{:.12f},{:.9f},{:.9f},{:.9f}\n", t, seg.name, r.x(), r.y(), r.z(),
                              p.x(), p.y(), p.z());
    }
    for (const auto& b : state.boards) WriteRotationCsvRow(corners, t, b, world.scene());
  }
  if (scene.kind == SceneKind::kControlPoints) {
    std::ofstream cp(out / "control_points.csv");
    cp << "name,x,y,z\n";
    for (const auto& p : Scene::ControlPoints(*rig.volume)) {
      cp << fmt::format("{},{:.9f},{:.9f},{:.9f}\n", p.name, p.point_in_world.x(), p.point_in_world.y(),
                        p.point_in_world.z());
    }
  }
  nlohmann::json summary{{"rig", args.rig},
                         {"scene", SceneKindName(scene.kind)},
                         {"motion", args.motion},
                         {"format", args.format},
                         {"field_order", capture::FieldOrderName(options.field_order)},
                         {"rate", {args.fps, 1}},
                         {"frames", frames},
                         {"seed", args.seed},
                         {"world", world.Key()},
                         {"faults", faults.ToJson()},
                         {"render_seconds", elapsed},
                         {"edge_pixel_fraction", total_pixels ? double(total_edges) / double(total_pixels) : 0.0}};
  std::ofstream(out / "take.json") << summary.dump(2) << "\n";
  std::ofstream(out / "faults.json") << faults.ToJson().dump(2) << "\n";

  // Contact sheet: the middle frame of every camera, 3 per row.
  if (!sheet_tiles.empty()) {
    const cv::Mat& any = sheet_tiles.begin()->second;
    const int cols = std::min<int>(3, static_cast<int>(rig.cameras.size()));
    const int rows = (static_cast<int>(rig.cameras.size()) + cols - 1) / cols;
    cv::Mat sheet(rows * any.rows, cols * any.cols, CV_8UC3, cv::Scalar::all(0));
    for (std::size_t i = 0; i < rig.cameras.size(); ++i) {
      const cv::Mat& tile = sheet_tiles[rig.cameras[i].name];
      tile.copyTo(sheet(cv::Rect(static_cast<int>(i % cols) * any.cols, static_cast<int>(i / cols) * any.rows,
                                 tile.cols, tile.rows)));
    }
    cv::imwrite((out / "contact_sheet.png").string(), sheet);
  }
  fmt::print("swimcap-sim: {} cameras x {} frames in {:.1f} s -> {}\n", rig.cameras.size(), frames, elapsed,
             out.string());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"swimcap-sim: simulated takes with ground truth (docs/simulator.md)"};
  app.require_subcommand(1);
  RenderArgs r;
  auto* render = app.add_subcommand("render", "render a take: frames, silhouettes, poses, rig");
  render->add_option("--rig", r.rig, "rig file, or built-in pool6 / gaitlab8")->capture_default_str();
  render->add_option("--scene", r.scene, "pool | lab | calibration | control-points (default from the rig)");
  render->add_option("--motion", r.motion, "none | ball | crawl | gait")->capture_default_str();
  render->add_option("--format", r.format, "dv | yuv420p | rgb24 | mono8")->capture_default_str();
  render->add_option("--seconds", r.seconds, "take length")->capture_default_str()->check(CLI::Range(0.04, 600.0));
  render->add_option("--fps", r.fps, "frames per second")->capture_default_str()->check(CLI::Range(1, 240));
  render->add_option("--seed", r.seed, "world seed (ripples, foam, noise)")->capture_default_str();
  render->add_flag("--infrared", r.infrared, "lab: grayscale IR look");
  render->add_option("--noise", r.noise_sigma, "sensor noise sigma, 8-bit levels")->capture_default_str();
  render->add_option("--edge-samples", r.edge_samples, "AA samples per axis at edges")->capture_default_str();
  render->add_option("--preview-every", r.preview_every, "write a PNG preview every N frames (0: none)")
      ->capture_default_str();
  render->add_option("--cameras", r.cameras, "comma-separated subset of the rig's cameras");
  render->add_option("--threads", r.threads, "render threads")->capture_default_str()->check(CLI::Range(1, 64));
  render->add_option("--drift-ppm", r.drift_ppm, "frame clock drift (scene time of frame k)")->capture_default_str();
  render->add_option("--phase-ns", r.phase_ns, "first frame's scene time")->capture_default_str();
  render->add_option("--out", r.out, "output directory")->required();

  std::string layout, rig_out;
  auto* rig = app.add_subcommand("rig", "write a built-in rig layout as a rig file");
  rig->add_option("--layout", layout, "pool6 | gaitlab8")->required();
  rig->add_option("--out", rig_out, "rig file to write")->required();

  CLI11_PARSE(app, argc, argv);
  if (render->parsed()) return Render(r);
  if (rig->parsed()) {
    auto built = BuiltinRig(layout);
    if (!built) {
      fmt::print(stderr, "swimcap-sim: {}\n", built.error().message);
      return 2;
    }
    if (auto st = WriteRigFile(*built, rig_out); !st) {
      fmt::print(stderr, "swimcap-sim: {}\n", st.error().ToString());
      return 1;
    }
    fmt::print("swimcap-sim: wrote {} ({} cameras)\n", rig_out, built->cameras.size());
  }
  return 0;
}

// CLI of the segment stage: `swimcap-process segment --empty E --input I --output DIR`.
// E and I are a video file (anything FFmpeg reads through OpenCV: .mkv, .dv, .avi) or a
// folder of images (sorted by name). Writes DIR/<camera>_<frame:06>.png (0/255, lossless)
// and DIR/<camera>.area.csv (frame,area_px).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "processing/io/input_error.h"
#include "processing/io/progress.h"
#include "processing/segment/segmenter.h"

namespace swimcap::processing {
namespace segment {
namespace {

namespace fs = std::filesystem;

/// Frames of a video file or an image folder, one at a time.
class FrameSource {
 public:
  explicit FrameSource(const std::string& path) : path_(path) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
      for (const auto& entry : fs::directory_iterator(path)) {
        std::string ext = entry.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
        if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
          images_.push_back(entry.path().string());
      }
      std::sort(images_.begin(), images_.end());
      if (images_.empty()) throw InputError(path, "", "no image (png, jpg, bmp, tif) in the folder");
    } else {
      if (!fs::exists(path, ec)) throw InputError(path, "", "no such file or folder");
      video_ = std::make_unique<cv::VideoCapture>(path, cv::CAP_FFMPEG);
      if (!video_->isOpened()) throw InputError(path, "", "cannot open as a video");
    }
  }
  long Count() const {
    if (video_) return static_cast<long>(video_->get(cv::CAP_PROP_FRAME_COUNT));
    return static_cast<long>(images_.size());
  }
  bool Next(cv::Mat& frame) {
    if (video_) return video_->read(frame);
    if (next_ >= images_.size()) return false;
    frame = cv::imread(images_[next_], cv::IMREAD_COLOR);
    if (frame.empty()) throw InputError(images_[next_], "", "cannot read as an image");
    ++next_;
    return true;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unique_ptr<cv::VideoCapture> video_;
  std::vector<std::string> images_;
  std::size_t next_ = 0;
};

struct SegmentCli {
  std::string empty, input, output, camera = "cam", mode;
  int max_learn = 0;
  std::vector<double> foam_rgb;
  SegmentOptions options;
};

void Run(SegmentCli& cli) {
  cli.options.mode = cli.mode.empty() ? ModeFromCameraName(cli.camera) : ParseCameraMode(cli.mode);
  if (!cli.foam_rgb.empty()) {
    if (cli.foam_rgb.size() != 3) throw OptionsError("foam-rgb", "expected three values R G B");
    cli.options.foam_rgb = {cli.foam_rgb[0], cli.foam_rgb[1], cli.foam_rgb[2]};
  }
  cli.options.Check();
  Segmenter segmenter(cli.options);
  {
    FrameSource empty(cli.empty);
    cv::Mat frame;
    ProgressBar bar("learn " + cli.camera, std::max(1L, empty.Count()));
    while (empty.Next(frame)) {
      try {
        segmenter.Learn(frame);
      } catch (const std::invalid_argument& e) {
        throw InputError(cli.empty, fmt::format("frame {}", segmenter.frames_learned()), e.what());
      }
      bar.Advance();
      if (cli.max_learn > 0 && segmenter.frames_learned() >= cli.max_learn) break;
    }
    if (segmenter.frames_learned() == 0) throw InputError(cli.empty, "", "no frame to learn the background from");
    segmenter.Freeze();
  }
  fs::create_directories(cli.output);
  const std::string csv_path = (fs::path(cli.output) / (cli.camera + ".area.csv")).string();
  std::ofstream csv(csv_path);
  if (!csv) throw InputError(csv_path, "", "cannot write");
  csv << "frame,area_px\n";
  FrameSource input(cli.input);
  ProgressBar bar("segment " + cli.camera, std::max(1L, input.Count()));
  cv::Mat frame;
  long index = 0;
  for (; input.Next(frame); ++index) {
    cv::Mat mask;
    try {
      mask = segmenter.Apply(frame);
    } catch (const std::invalid_argument& e) {
      throw InputError(cli.input, fmt::format("frame {}", index), e.what());
    }
    const std::string png = (fs::path(cli.output) / fmt::format("{}_{:06}.png", cli.camera, index)).string();
    if (!cv::imwrite(png, mask)) throw InputError(png, "", "cannot write");
    csv << index << ',' << cv::countNonZero(mask) << '\n';
    bar.Advance();
  }
  bar.Finish();
  if (!csv.flush()) throw InputError(csv_path, "", "write failed");
  std::printf("%s (%s): learned %d frames, segmented %ld frames -> %s\n", cli.camera.c_str(),
              CameraModeName(cli.options.mode), segmenter.frames_learned(), index, cli.output.c_str());
}

}  // namespace
}  // namespace segment

void RegisterSegmentCommands(CLI::App& app) {
  auto cli = std::make_shared<segment::SegmentCli>();
  segment::SegmentOptions& o = cli->options;
  CLI::App* cmd = app.add_subcommand("segment", "Silhouettes from a background learned on an empty sequence");
  cmd->add_option("--empty", cli->empty, "Empty-scene video file or image folder to learn from")->required();
  cmd->add_option("--input,-i", cli->input, "Video file or image folder to segment")->required();
  cmd->add_option("--output,-o", cli->output, "Folder for <camera>_NNNNNN.png and <camera>.area.csv")->required();
  cmd->add_option("--camera", cli->camera, "Camera name (file names; mode from it unless --mode)")->capture_default_str();
  cmd->add_option("--mode", cli->mode, "lateral, bottom or ir (default: from the camera name)");
  cmd->add_option("--max-learn", cli->max_learn, "Empty frames learned at most (0: all)")->capture_default_str();
  cmd->add_option("--history", o.history, "MOG2 history while learning (frames)")->capture_default_str();
  cmd->add_option("--var-threshold", o.var_threshold, "MOG2 squared Mahalanobis threshold")->capture_default_str();
  cmd->add_option("--mixtures", o.mixtures, "Gaussians per pixel")->capture_default_str();
  cmd->add_option("--foam-rgb", cli->foam_rgb, "Sampled foam colour R G B (0..255)")->expected(3);
  cmd->add_option("--foam-tolerance", o.foam_tolerance, "Distance from the background-foam line, levels (0: off)")
      ->capture_default_str();
  cmd->add_option("--bottom-brightness", o.bottom_brightness, "Bottom mode: luma at or above which is background")
      ->capture_default_str();
  cmd->add_option("--ir-threshold", o.ir_threshold, "IR mode: luma difference that is foreground")->capture_default_str();
  cmd->add_option("--closing-radius", o.closing_radius, "Morphological closing radius, px (0: off)")->capture_default_str();
  cmd->add_option("--min-blob-area", o.min_blob_area, "Drop foreground blobs smaller than this, px")->capture_default_str();
  cmd->add_flag("!--no-edge-refine", o.edge_refine, "Keep the silhouette rim as MOG2 gives it");
  cmd->callback([cli] { segment::Run(*cli); });
}

}  // namespace swimcap::processing

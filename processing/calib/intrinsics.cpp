#include "processing/calib/intrinsics.h"

#include <glob.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/atomic_file.h"
#include "processing/io/input_error.h"
#include "processing/io/progress.h"

namespace swimcap::processing::calib {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool HasImageExtension(const fs::path& path) {
  static const std::set<std::string> kExtensions = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"};
  return kExtensions.count(Lower(path.extension().string())) != 0;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

struct ZhangRun {
  cv::Mat camera_matrix, distortion;
  std::vector<double> view_rms;  // per view
  double sum_squared = 0;        // over all corners
  std::size_t corners = 0;
};

ZhangRun RunZhang(const std::vector<const BoardView*>& views, cv::Size image_size,
                  const IntrinsicsOptions& options) {
  const std::vector<cv::Point3f> object = options.board.ObjectPoints();
  std::vector<std::vector<cv::Point3f>> object_points(views.size(), object);
  std::vector<std::vector<cv::Point2f>> image_points;
  for (const BoardView* v : views) image_points.push_back(v->corners);
  int flags = 0;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  ZhangRun run;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::calibrateCamera(object_points, image_points, image_size, run.camera_matrix, run.distortion, rvecs,
                      tvecs, flags,
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12));
  for (std::size_t i = 0; i < views.size(); ++i) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object, rvecs[i], tvecs[i], run.camera_matrix, run.distortion, projected);
    double sum = 0;
    for (std::size_t j = 0; j < projected.size(); ++j) {
      const cv::Point2f d = projected[j] - image_points[i][j];
      sum += static_cast<double>(d.x) * d.x + static_cast<double>(d.y) * d.y;
    }
    run.view_rms.push_back(std::sqrt(sum / static_cast<double>(projected.size())));
    run.sum_squared += sum;
    run.corners += projected.size();
  }
  return run;
}

Intrinsics ToIntrinsics(const ZhangRun& run, cv::Size image_size) {
  Intrinsics in;
  in.width = image_size.width;
  in.height = image_size.height;
  const cv::Mat k = run.camera_matrix;
  in.fx = k.at<double>(0, 0);
  in.fy = k.at<double>(1, 1);
  in.cx = k.at<double>(0, 2);
  in.cy = k.at<double>(1, 2);
  const cv::Mat d = run.distortion.reshape(1, 1);
  const auto coefficient = [&](int i) { return i < d.cols ? d.at<double>(0, i) : 0.0; };
  in.k1 = coefficient(0);
  in.k2 = coefficient(1);
  in.p1 = coefficient(2);
  in.p2 = coefficient(3);
  in.k3 = coefficient(4);
  return in;
}

std::vector<BoardView> DetectInImages(const std::vector<std::string>& files, const IntrinsicsOptions& options,
                                      cv::Size& image_size, std::vector<std::string>& no_board) {
  std::vector<BoardView> views;
  ProgressBar progress("calib intrinsics: finding the board", static_cast<long>(files.size()));
  for (const std::string& file : files) {
    const cv::Mat gray = cv::imread(file, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw InputError(file, "", "cannot read image (missing, unreadable or not an image OpenCV can decode)");
    if (image_size.empty()) {
      image_size = gray.size();
    } else if (gray.size() != image_size) {
      throw InputError(file, "image size",
                       fmt::format("{}x{} differs from {}x{} of {}: all images of one camera must have one size",
                                   gray.cols, gray.rows, image_size.width, image_size.height, files.front()));
    }
    BoardView view;
    view.source = file;
    if (DetectBoard(gray, options.board, view)) {
      views.push_back(std::move(view));
    } else {
      no_board.push_back(file);
    }
    progress.Advance();
  }
  return views;
}

std::vector<BoardView> DetectInVideo(const std::string& path, const IntrinsicsOptions& options,
                                     cv::Size& image_size, std::vector<std::string>& no_board) {
  if (!fs::exists(path)) throw InputError(path, "", "video file does not exist");
  cv::VideoCapture capture(path, cv::CAP_FFMPEG);
  if (!capture.isOpened()) throw InputError(path, "", "cannot open video (not a file OpenCV/FFmpeg can decode)");
  const auto frame_count = static_cast<long>(capture.get(cv::CAP_PROP_FRAME_COUNT));
  const long stride = std::max(1L, frame_count / options.video_candidates);
  std::vector<BoardView> views;
  ProgressBar progress("calib intrinsics: searching video frames",
                       frame_count > 0 ? (frame_count + stride - 1) / stride : 1);
  cv::Mat frame, gray;
  long decoded = 0;
  for (long index = 0;; ++index) {
    if (index % stride != 0) {
      if (!capture.grab()) break;
      continue;
    }
    if (!capture.read(frame) || frame.empty()) break;
    ++decoded;
    if (frame.channels() == 3) cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
    else if (frame.channels() == 4) cv::cvtColor(frame, gray, cv::COLOR_BGRA2GRAY);
    else gray = frame;
    if (gray.depth() != CV_8U) throw InputError(path, "pixel format", "only 8-bit video frames are supported");
    if (image_size.empty()) image_size = gray.size();
    BoardView view;
    view.source = fmt::format("{}#{}", path, index);
    if (DetectBoard(gray, options.board, view)) views.push_back(std::move(view));
    else no_board.push_back(view.source);
    progress.Advance();
  }
  if (decoded == 0) throw InputError(path, "", "no frame could be decoded");
  return views;
}

}  // namespace

void IntrinsicsOptions::Check() const {
  if (board.cols < 2 || board.rows < 2)
    throw OptionsError("board", fmt::format("needs at least 2x2 inner corners, got {}x{}", board.cols, board.rows));
  if (board.cols == board.rows)
    throw OptionsError("board", "a square board (cols == rows) is ambiguous under rotation; use cols != rows");
  if (!(board.square_size_m > 0) || !std::isfinite(board.square_size_m))
    throw OptionsError("square-size", fmt::format("must be a positive length in metres, got {}", board.square_size_m));
  if (min_images < 3) throw OptionsError("min-images", fmt::format("must be >= 3, got {}", min_images));
  if (max_images < min_images)
    throw OptionsError("max-images", fmt::format("must be >= min-images ({}), got {}", min_images, max_images));
  if (outlier_factor != 0 && !(outlier_factor > 1))
    throw OptionsError("outlier-factor", fmt::format("must be 0 (off) or > 1, got {}", outlier_factor));
  if (video_candidates < min_images)
    throw OptionsError("video-candidates", fmt::format("must be >= min-images, got {}", video_candidates));
  if (coverage_grid < 1 || coverage_grid > 16)
    throw OptionsError("coverage-grid", fmt::format("must be in [1, 16], got {}", coverage_grid));
  if (camera_name.empty() || camera_name.find('/') != std::string::npos)
    throw OptionsError("camera-name", "must be non-empty and contain no '/'");
}

int IntrinsicsResult::views_used() const {
  return static_cast<int>(std::count_if(views.begin(), views.end(), [](const ViewError& v) { return !v.rejected; }));
}

IntrinsicsResult CalibrateFromViews(const std::vector<BoardView>& all_views, cv::Size image_size,
                                    const IntrinsicsOptions& options, const std::string& source) {
  options.Check();
  if (static_cast<int>(all_views.size()) < options.min_images)
    throw InputError(source, "", fmt::format("the {}x{} board was found in {} view(s), at least {} are needed",
                                             options.board.cols, options.board.rows, all_views.size(),
                                             options.min_images));
  const std::size_t corners = static_cast<std::size_t>(options.board.cols * options.board.rows);
  for (const BoardView& v : all_views) {
    if (v.corners.size() != corners)
      throw InputError(v.source, "corners", fmt::format("{} corners, the board has {}", v.corners.size(), corners));
  }
  std::vector<BoardView> chosen = all_views;
  if (static_cast<int>(chosen.size()) > options.max_images)
    chosen = SelectViewsForCoverage(chosen, image_size, options.coverage_grid, options.max_images);

  std::vector<const BoardView*> views;
  for (const BoardView& v : chosen) views.push_back(&v);
  const auto zhang = [&](const std::vector<const BoardView*>& subset) {
    try {
      return RunZhang(subset, image_size, options);
    } catch (const cv::Exception& e) {
      throw InputError(source, "", "cv::calibrateCamera failed (degenerate views, e.g. all boards parallel?): " + e.err);
    }
  };
  ZhangRun run = zhang(views);

  IntrinsicsResult result;
  result.board = options.board;
  for (std::size_t i = 0; i < views.size(); ++i) result.views.push_back({views[i]->source, run.view_rms[i], false});

  if (options.outlier_factor > 0) {
    const double limit = options.outlier_factor * Median(run.view_rms);
    std::vector<const BoardView*> kept;
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (run.view_rms[i] > limit) result.views[i].rejected = true;
      else kept.push_back(views[i]);
    }
    if (kept.size() < views.size() && static_cast<int>(kept.size()) >= options.min_images) {
      run = zhang(kept);
      std::size_t k = 0;
      for (ViewError& v : result.views) {
        if (!v.rejected) v.rms_px = run.view_rms[k++];
      }
    } else {
      for (ViewError& v : result.views) v.rejected = false;  // too few left: keep all
    }
  }
  result.intrinsics = ToIntrinsics(run, image_size);
  result.rms_px = std::sqrt(run.sum_squared / static_cast<double>(run.corners));
  return result;
}

bool IsVideoPath(const std::string& input) {
  static const std::set<std::string> kExtensions = {".avi", ".mkv", ".mp4", ".mov", ".dv", ".mjpeg", ".webm"};
  return kExtensions.count(Lower(fs::path(input).extension().string())) != 0;
}

std::vector<std::string> ListImages(const std::string& input) {
  std::vector<std::string> files;
  const bool is_glob = input.find_first_of("*?[") != std::string::npos;
  if (is_glob) {
    const fs::path folder = fs::path(input).parent_path();
    if (!folder.empty() && !fs::is_directory(folder))
      throw InputError(input, "", fmt::format("folder '{}' of the pattern does not exist", folder.string()));
    glob_t matches{};
    const int rc = ::glob(input.c_str(), GLOB_NOSORT, nullptr, &matches);
    if (rc != 0 && rc != GLOB_NOMATCH) {
      globfree(&matches);
      throw InputError(input, "", "cannot expand the pattern (read error)");
    }
    for (std::size_t i = 0; i < matches.gl_pathc; ++i) {
      if (fs::is_regular_file(matches.gl_pathv[i])) files.emplace_back(matches.gl_pathv[i]);
    }
    globfree(&matches);
  } else {
    std::error_code error;
    if (!fs::exists(input, error)) throw InputError(input, "", "image folder does not exist");
    if (!fs::is_directory(input, error))
      throw InputError(input, "", "not a folder, a glob pattern or a video (by extension)");
    for (const auto& entry : fs::directory_iterator(input, error)) {
      if (entry.is_regular_file() && HasImageExtension(entry.path())) files.push_back(entry.path().string());
    }
    if (error) throw InputError(input, "", "cannot list folder: " + error.message());
  }
  std::sort(files.begin(), files.end());
  if (files.empty())
    throw InputError(input, "", is_glob ? "the pattern matches no file"
                                        : "the folder holds no image (.jpg .jpeg .png .bmp .tif .tiff .pgm .ppm)");
  return files;
}

IntrinsicsResult CalibrateIntrinsics(const std::string& input, const IntrinsicsOptions& options) {
  options.Check();
  cv::Size image_size;
  std::vector<std::string> no_board;
  std::vector<BoardView> views = IsVideoPath(input) ? DetectInVideo(input, options, image_size, no_board)
                                                    : DetectInImages(ListImages(input), options, image_size, no_board);
  if (static_cast<int>(views.size()) < options.min_images) {
    throw InputError(input, "", fmt::format("the {}x{} inner-corner board was found in {} of {} images, at least {} "
                                            "are needed (check --board: inner corners, not squares)",
                                            options.board.cols, options.board.rows, views.size(),
                                            views.size() + no_board.size(), options.min_images));
  }
  IntrinsicsResult result = CalibrateFromViews(views, image_size, options, input);
  result.no_board = std::move(no_board);
  return result;
}

std::string IntrinsicsToYaml(const IntrinsicsResult& result, const std::string& camera_name) {
  const Intrinsics& in = result.intrinsics;
  const cv::Mat k = (cv::Mat_<double>(3, 3) << in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  const cv::Mat d = (cv::Mat_<double>(1, 5) << in.k1, in.k2, in.p1, in.p2, in.k3);
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs.writeComment("swimcap-process calib intrinsics (OpenCV camera model; distortion k1 k2 p1 p2 k3)");
  fs << "image_width" << in.width << "image_height" << in.height;
  fs << "board_width" << result.board.cols << "board_height" << result.board.rows;
  fs << "square_size" << result.board.square_size_m;
  fs << "camera_matrix" << k << "distortion_coefficients" << d;
  fs << "avg_reprojection_error" << result.rms_px;
  fs << "nframes" << result.views_used();
  fs << "views" << "[";
  for (const ViewError& v : result.views)
    fs << "{" << "source" << v.source << "rms_px" << v.rms_px << "rejected" << static_cast<int>(v.rejected) << "}";
  fs << "]";
  fs << "no_board" << "[";
  for (const std::string& s : result.no_board) fs << s;
  fs << "]";
  // The same camera as a one-camera rig (docs/file-formats.md "Rig file").
  fs << "rig_format_version" << 1;
  fs << "cameras" << "[";
  fs << "{" << "name" << camera_name << "image_width" << in.width << "image_height" << in.height;
  fs << "camera_matrix" << k << "distortion_coefficients" << d;
  fs << "cam_from_world_rotation" << cv::Mat(cv::Mat::eye(3, 3, CV_64F));
  fs << "cam_from_world_translation" << cv::Mat(cv::Mat::zeros(3, 1, CV_64F));
  fs << "}" << "]";
  return fs.releaseAndGetString();
}

void WriteIntrinsicsFile(const IntrinsicsResult& result, const std::string& camera_name, const std::string& path) {
  const Status status = WriteFileAtomically(path, IntrinsicsToYaml(result, camera_name));
  if (!status) throw InputError(path, "", "cannot write: " + status.error().message);
}

}  // namespace swimcap::processing::calib

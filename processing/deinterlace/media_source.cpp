#include "processing/deinterlace/media_source.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/recording/sidecar/manifest.h"
#include "processing/deinterlace/deinterlace.h"
#include "processing/io/input_error.h"
#include "processing/timing/take_parts.h"

namespace swimcap::processing::deinterlace {

namespace fs = std::filesystem;
namespace rec = capture::recording;

// A recording's media files are read with OpenCV's FFmpeg backend (colour), the n-th
// picture paired with the n-th frames.csv line that has a picture, as TakeReader pairs them
// (TakeReader decodes luma/yuv420p; its PAL DV frame-thread bug is fixed: slice threads).
// The node's part folders follow the node folder (processing/timing/take_parts.h): their
// files continue the segment numbers, their media indices continue the index.
struct MediaSource::Take {
  std::string folder;
  std::vector<std::string> files;  // media files in segment order
  std::vector<rec::FrameRecord> records;  // frames.csv lines with a picture, in order
  std::string frames_csv;
  std::size_t next = 0;
  std::uint32_t segment = 0;
  std::unique_ptr<cv::VideoCapture> video;
};

bool MediaSource::IsNodeFolder(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec) && fs::exists(fs::path(path) / "manifest.json", ec);
}

MediaSource::MediaSource(const std::string& path, const std::string& camera, capture::FieldOrder order)
    : where_(path) {
  std::error_code ec;
  if (IsNodeFolder(path)) {
    where_ = fmt::format("{}: camera {}", path, camera);
    // The node folder and its part folders (a node restarted during the take) as one camera.
    timing::CameraParts parts = timing::ReadCameraParts(path, camera);
    const rec::ManifestCamera* mc = &parts.camera;
    auto parsed = capture::ParseFieldOrder(mc->format.field_order);
    if (!parsed)
      throw InputError((fs::path(path) / "manifest.json").string(),
                       fmt::format("cameras[{}].format.field_order", camera), parsed.error().message);
    order_ = *parsed;
    if (mc->format.rate_num > 0 && mc->format.rate_den > 0)
      frame_period_ns_ = FramePeriod(mc->format.rate_num, mc->format.rate_den).count();
    take_ = std::make_unique<Take>();
    take_->folder = path;
    take_->files = parts.files;
    take_->frames_csv = parts.frames_csv.front();
    for (const rec::FrameRecord& r : parts.frames)
      if (rec::InMedia(r.status)) take_->records.push_back(r);
    count_ = static_cast<std::int64_t>(take_->records.size());
  } else if (fs::is_directory(path, ec)) {
    for (const auto& entry : fs::directory_iterator(path)) {
      std::string ext = entry.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
        images_.push_back(entry.path().string());
    }
    std::sort(images_.begin(), images_.end());
    if (images_.empty()) throw InputError(path, "", "no image (png, jpg, bmp, tif) in the folder and no manifest.json");
    count_ = static_cast<std::int64_t>(images_.size());
    order_ = capture::FieldOrder::kProgressive;
  } else {
    if (!fs::exists(path, ec)) throw InputError(path, "", "no such file or folder");
    try {
      order_ = ProbeFieldOrder(path);
    } catch (const std::runtime_error& e) {
      throw InputError(path, "", e.what());
    }
    video_ = std::make_unique<cv::VideoCapture>(path, cv::CAP_FFMPEG);
    if (!video_->isOpened()) throw InputError(path, "", "cannot open as a video");
    const double n = video_->get(cv::CAP_PROP_FRAME_COUNT);
    count_ = n > 0 ? static_cast<std::int64_t>(n) : -1;
    const double fps = video_->get(cv::CAP_PROP_FPS);
    if (fps > 0) frame_period_ns_ = static_cast<std::int64_t>(1e9 / fps + 0.5);
  }
  if (order != capture::FieldOrder::kUnknown) order_ = order;
}

MediaSource::~MediaSource() = default;

bool MediaSource::Next(MediaFrame& frame) {
  if (take_) {
    Take& t = *take_;
    if (t.next >= t.records.size()) return false;
    const rec::FrameRecord& r = t.records[t.next];
    if (r.segment >= t.files.size())
      throw InputError(t.frames_csv, fmt::format("frame {}", r.index),
                       fmt::format("segment {} but the manifest lists {} media file(s)", r.segment, t.files.size()));
    if (!t.video || r.segment != t.segment) {
      const std::string file = (fs::path(t.folder) / t.files[r.segment]).string();
      t.video = std::make_unique<cv::VideoCapture>(file, cv::CAP_FFMPEG);
      if (!t.video->isOpened()) throw InputError(file, "", "cannot open as a video");
      t.segment = r.segment;
    }
    if (!t.video->read(frame.bgr))
      throw InputError((fs::path(t.folder) / t.files[r.segment]).string(), fmt::format("frame {}", r.index),
                       fmt::format("the media file ends before this frame, which {} says it holds", t.frames_csv));
    if (frame.bgr.channels() == 1) cv::cvtColor(frame.bgr, frame.bgr, cv::COLOR_GRAY2BGR);
    frame.index = r.index;
    frame.record = r;
    ++t.next;
    return true;
  }
  frame.record = rec::FrameRecord{};
  if (video_) {
    if (!video_->read(frame.bgr)) return false;
    if (frame.bgr.channels() == 1) cv::cvtColor(frame.bgr, frame.bgr, cv::COLOR_GRAY2BGR);
  } else {
    if (next_image_ >= images_.size()) return false;
    frame.bgr = cv::imread(images_[next_image_], cv::IMREAD_COLOR);
    if (frame.bgr.empty()) throw InputError(images_[next_image_], "", "cannot read as an image");
    ++next_image_;
  }
  frame.index = position_++;
  frame.record.index = frame.index;
  frame.record.session_ns = frame.record.host_ns = frame.record.device_ns = kInvalidTimeNs;
  return true;
}

}  // namespace swimcap::processing::deinterlace

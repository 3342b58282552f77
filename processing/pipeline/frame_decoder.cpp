#include "processing/pipeline/frame_decoder.h"

#include <filesystem>

#include <fmt/format.h>

#include "capture/recording/sidecar/manifest.h"
#include "processing/io/input_error.h"

namespace swimcap::processing::pipeline {

namespace rec = capture::recording;
namespace fs = std::filesystem;

FrameDecoder::FrameDecoder(const std::string& node_dir, const std::string& camera)
    : where_(node_dir + ": camera " + camera) {
  const std::string manifest_path = (fs::path(node_dir) / "manifest.json").string();
  auto manifest = rec::ReadManifest(manifest_path);
  if (!manifest) throw InputError("", "", manifest.error().message);
  const rec::ManifestCamera* mc = manifest->Find(camera);
  if (mc == nullptr) throw InputError(manifest_path, "cameras", "no camera '" + camera + "'");
  auto order = capture::ParseFieldOrder(mc->format.field_order);
  if (!order) throw InputError(manifest_path, "cameras[" + camera + "].format.field_order", order.error().message);
  order_ = *order;
  for (const std::string& f : mc->files) files_.push_back((fs::path(node_dir) / f).string());
  if (files_.empty()) throw InputError(manifest_path, "cameras[" + camera + "].files", "no media files");
  const std::string csv = (fs::path(node_dir) / mc->frames_csv).string();
  auto frames = rec::ReadFramesCsv(csv);
  if (!frames) throw InputError("", "", frames.error().message);
  for (const rec::FrameRecord& r : frames->records)
    if (r.index >= 0) records_.push_back(r);
  frames_ = static_cast<std::int64_t>(records_.size());
}

bool FrameDecoder::OpenSegment(std::uint32_t segment) {
  if (segment >= files_.size())
    throw InputError(where_, fmt::format("segment {}", segment), "frames.csv names a media file the manifest does not list");
  capture_.release();
  if (!capture_.open(files_[segment], cv::CAP_FFMPEG)) throw InputError(files_[segment], "", "cannot open the media file");
  segment_ = segment;
  open_ = true;
  return true;
}

bool FrameDecoder::Next(cv::Mat& bgr, std::int64_t& index) {
  if (next_ >= records_.size()) return false;
  const rec::FrameRecord& r = records_[next_];
  if (!open_ || r.segment != segment_) OpenSegment(r.segment);
  if (!capture_.read(bgr) || bgr.empty())
    throw InputError(files_[segment_], fmt::format("frame {}", r.index),
                     "the media file ends before this frame, which frames.csv lists");
  if (bgr.type() != CV_8UC3) throw InputError(files_[segment_], fmt::format("frame {}", r.index), "not an 8-bit colour picture");
  index = r.index;
  ++next_;
  return true;
}

}  // namespace swimcap::processing::pipeline

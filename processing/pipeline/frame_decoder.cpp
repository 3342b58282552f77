#include "processing/pipeline/frame_decoder.h"

#include <filesystem>

#include <fmt/format.h>

#include <opencv2/core.hpp>

#include "capture/recording/sidecar/manifest.h"
#include "processing/deinterlace/deinterlace.h"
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

struct ColourBobber::Impl {
  std::unique_ptr<deinterlace::Bobber> planes[3];
};

ColourBobber::ColourBobber(const std::string& filter, int width, int height, capture::FieldOrder order)
    : impl_(std::make_unique<Impl>()) {
  for (auto& b : impl_->planes)
    b = std::make_unique<deinterlace::Bobber>(deinterlace::ParseFilter(filter), width, height, CV_8UC1, order);
}

ColourBobber::~ColourBobber() = default;

std::vector<cv::Mat> ColourBobber::Merge(std::vector<cv::Mat> planes[3]) {
  if (planes[0].size() != planes[1].size() || planes[0].size() != planes[2].size())
    throw std::runtime_error("deinterlace: the colour planes gave different numbers of fields");
  std::vector<cv::Mat> out;
  for (std::size_t i = 0; i < planes[0].size(); ++i) {
    cv::Mat bgr;
    cv::merge(std::vector<cv::Mat>{planes[0][i], planes[1][i], planes[2][i]}, bgr);
    out.push_back(bgr);
  }
  return out;
}

std::vector<cv::Mat> ColourBobber::Push(const cv::Mat& bgr) {
  std::vector<cv::Mat> channels;
  cv::split(bgr, channels);
  std::vector<cv::Mat> planes[3];
  for (int c = 0; c < 3; ++c) planes[c] = impl_->planes[c]->Push(channels[static_cast<std::size_t>(c)]);
  return Merge(planes);
}

std::vector<cv::Mat> ColourBobber::Flush() {
  std::vector<cv::Mat> planes[3];
  for (int c = 0; c < 3; ++c) planes[c] = impl_->planes[c]->Flush();
  return Merge(planes);
}

}  // namespace swimcap::processing::pipeline

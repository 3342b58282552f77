#include "processing/segment/segment_stage.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "processing/deinterlace/deinterlace.h"
#include "processing/deinterlace/media_source.h"
#include "processing/io/input_error.h"
#include "processing/io/progress.h"

namespace swimcap::processing::segment {

namespace fs = std::filesystem;
namespace di = deinterlace;

const char* PicturesName(Pictures pictures) {
  switch (pictures) {
    case Pictures::kFrames: return "frames";
    case Pictures::kFields: return "fields";
    case Pictures::kBob: return "bob";
  }
  return "?";
}

Pictures ParsePictures(const std::string& name) {
  if (name == "frames") return Pictures::kFrames;
  if (name == "fields") return Pictures::kFields;
  if (name == "bob") return Pictures::kBob;
  throw OptionsError("pictures", fmt::format("expected frames, fields or bob, got '{}'", name));
}

void SegmentStageOptions::Check() const {
  if (input.empty()) throw OptionsError("input", "required");
  if (background.empty()) throw OptionsError("empty", "required (the empty-scene source)");
  if (out_dir.empty()) throw OptionsError("output", "required");
  if (camera.empty()) throw OptionsError("camera", "must not be empty");
  if (camera.find('/') != std::string::npos) throw OptionsError("camera", "must not contain '/'");
  if (max_learn < 0) throw OptionsError("max-learn", fmt::format("must be >= 0, got {}", max_learn));
  if (first_frame >= 0 && last_frame >= 0 && last_frame < first_frame)
    throw OptionsError("frames", fmt::format("last frame {} before the first {}", last_frame, first_frame));
  if (pictures == Pictures::kBob) (void)di::ParseFilter(bob_filter);
  if (output_name.find('/') != std::string::npos || output_name == "." || output_name == "..")
    throw OptionsError("output-name", fmt::format("'{}' is not a file name", output_name));
  if (!select.empty() && layout != Layout::kCameraFolders)
    throw OptionsError("select", "needs the camera-folders layout");
  for (const auto& [picture, outputs] : select) {
    if (picture < 0) throw OptionsError("select", fmt::format("picture {} < 0", picture));
    if (outputs.empty()) throw OptionsError("select", fmt::format("picture {} has no output number", picture));
  }
  segment.Check();
}

namespace {

/// A picture to learn from or segment: the frame, or one field (in time order).
struct Picture {
  cv::Mat bgr;
  std::int64_t frame = 0;
  int field = 0;        ///< 0 first in time, 1 second (0 for whole frames)
  int parity = 0;       ///< which segmenter: 0 bottom/frame, 1 top (field-native)
};

/// Turns a source's frames into the pictures of `mode`, one frame at a time.
class PictureStream {
 public:
  PictureStream(di::MediaSource& source, Pictures mode, const std::string& filter)
      : source_(source), mode_(mode), filter_(filter) {
    if (mode_ != Pictures::kFrames && !source_.interlaced())
      throw InputError(source_.where(), "field_order",
                       fmt::format("{} pictures need an interlaced recording, this one is {}", PicturesName(mode_),
                                   capture::FieldOrderName(source_.field_order())));
    if (mode_ != Pictures::kFrames) order_ = di::FieldsInTimeOrder(source_.field_order());
  }
  /// Pictures of the next frame in [first, last] (plus bobbing context outside it); false
  /// at the end. `in_range` says whether the frame itself is inside.
  bool Next(std::vector<Picture>& out, std::int64_t first, std::int64_t last) {
    out.clear();
    di::MediaFrame f;
    // Past the last frame needed (bob: and its look-ahead frame) nothing more is read: a
    // recording damaged after the frames a selection uses still gives its masks.
    const std::int64_t needed = last < 0 ? -1 : last + (mode_ == Pictures::kBob ? 1 : 0);
    for (;;) {
      if ((needed >= 0 && last_read_ >= needed) || !source_.Next(f)) {
        if (bobber_ && !flushed_) {
          flushed_ = true;
          Collect(bobber_->Flush(), out, first, last);
          return true;
        }
        return false;
      }
      last_read_ = f.index;
      const bool in = (first < 0 || f.index >= first) && (last < 0 || f.index <= last);
      const bool context = mode_ == Pictures::kBob && !in &&
                           ((first >= 0 && f.index == first - 1) || (last >= 0 && f.index == last + 1));
      if (in || context) break;
      if (last >= 0 && f.index > last + 1) {
        if (bobber_ && !flushed_) {
          flushed_ = true;
          Collect(bobber_->Flush(), out, first, last);
          return true;
        }
        return false;
      }
    }
    frames_seen_ += (first < 0 || f.index >= first) && (last < 0 || f.index <= last) ? 1 : 0;
    switch (mode_) {
      case Pictures::kFrames: out.push_back({f.bgr, f.index, 0, 0}); break;
      case Pictures::kFields:
        out.push_back({di::ExtractField(f.bgr, order_.first), f.index, 0, order_.first == Field::kTop ? 1 : 0});
        out.push_back({di::ExtractField(f.bgr, order_.second), f.index, 1, order_.second == Field::kTop ? 1 : 0});
        break;
      case Pictures::kBob:
        if (!bobber_)
          bobber_ = std::make_unique<di::Bobber>(di::ParseFilter(filter_), f.bgr.cols, f.bgr.rows, CV_8UC3,
                                                 source_.field_order());
        pushed_.push_back(f.index);
        Collect(bobber_->Push(f.bgr), out, first, last);
        break;
    }
    return true;
  }
  std::int64_t frames_seen() const { return frames_seen_; }

 private:
  void Collect(std::vector<cv::Mat> fields, std::vector<Picture>& out, std::int64_t first, std::int64_t last) {
    for (cv::Mat& m : fields) {
      const std::int64_t frame = pushed_[bobbed_ / 2];
      const int k = static_cast<int>(bobbed_ % 2);
      ++bobbed_;
      if ((first < 0 || frame >= first) && (last < 0 || frame <= last)) out.push_back({m, frame, k, 0});
    }
  }

  di::MediaSource& source_;
  Pictures mode_;
  std::string filter_;
  std::pair<Field, Field> order_{Field::kFrame, Field::kFrame};
  std::unique_ptr<di::Bobber> bobber_;
  std::vector<std::int64_t> pushed_;
  std::size_t bobbed_ = 0;
  bool flushed_ = false;
  std::int64_t frames_seen_ = 0;
  std::int64_t last_read_ = -1;  ///< media index of the last frame read
};

}  // namespace

SegmentStageSummary RunSegmentStage(const SegmentStageOptions& options, std::FILE* log) {
  options.Check();
  const auto t0 = std::chrono::steady_clock::now();
  SegmentStageSummary summary;
  summary.camera = options.output_name.empty() ? options.camera : options.output_name;
  SegmentOptions seg = options.segment;
  if (options.mode_from_name) seg.mode = ModeFromCameraName(options.camera);
  summary.mode = seg.mode;
  // Field-native: the two parities see different rows, so each has its own model.
  const int models = options.pictures == Pictures::kFields ? 2 : 1;
  std::vector<std::unique_ptr<Segmenter>> segmenters;
  for (int i = 0; i < models; ++i) segmenters.push_back(std::make_unique<Segmenter>(seg));

  {  // Learn, spreading at most max_learn pictures per model evenly over the background
     // source. Each model (parity) keeps its own schedule: one shared schedule over the
     // interleaved pictures aliases with the parity (a step of exactly 2 learns only one).
    di::MediaSource empty(options.background,
                          options.background_camera.empty() ? options.camera : options.background_camera);
    PictureStream stream(empty, options.pictures, options.bob_filter);
    const std::int64_t available = empty.count() > 0 ? empty.count() : -1;  // pictures per model
    const double step = options.max_learn > 0 && available > options.max_learn
                            ? static_cast<double>(available) / options.max_learn
                            : 1.0;
    ProgressBar bar("learn " + options.camera, std::max<std::int64_t>(1, empty.count()), log);
    std::vector<Picture> pictures;
    std::vector<std::int64_t> seen(static_cast<std::size_t>(models), 0);
    std::vector<double> next(static_cast<std::size_t>(models), 0.0);
    while (stream.Next(pictures, -1, -1)) {
      for (const Picture& p : pictures) {
        const auto model = static_cast<std::size_t>(p.parity);
        Segmenter& segmenter = *segmenters[model];
        const bool take = static_cast<double>(seen[model]++) + 1e-9 >= next[model] &&
                          (options.max_learn == 0 || segmenter.frames_learned() < options.max_learn);
        if (!take) continue;
        next[model] += step;
        try {
          segmenter.Learn(p.bgr);
        } catch (const std::invalid_argument& e) {
          throw InputError(empty.where(), fmt::format("frame {}", p.frame), e.what());
        }
        ++summary.learned;
      }
      bar.Advance();
    }
    bar.Finish();
    for (auto& s : segmenters)
      if (s->frames_learned() == 0)
        throw InputError(empty.where(), "", "no picture to learn the background from");
    for (auto& s : segmenters) s->Freeze();
  }

  fs::create_directories(options.out_dir);
  const std::string name = options.output_name.empty() ? options.camera : options.output_name;
  const bool folders = options.layout == Layout::kCameraFolders;
  const fs::path mask_dir = folders ? fs::path(options.out_dir) / name : fs::path(options.out_dir);
  fs::create_directories(mask_dir);
  const std::string csv_path = (fs::path(options.out_dir) / (name + ".area.csv")).string();
  std::ofstream csv(csv_path);
  if (!csv) throw InputError(csv_path, "", "cannot write");
  const bool frames = options.pictures == Pictures::kFrames;
  const bool selected = !options.select.empty();
  csv << (selected ? "output,picture,frame,field,area_px\n" : frames ? "frame,area_px\n" : "picture,frame,field,area_px\n");

  // A selection narrows the frame range to the frames it needs.
  std::int64_t first = options.first_frame, last = options.last_frame;
  if (selected) {
    const std::int64_t lo = frames ? options.select.begin()->first : options.select.begin()->first / 2;
    const std::int64_t hi = frames ? options.select.rbegin()->first : options.select.rbegin()->first / 2;
    first = std::max(first, lo);
    last = last < 0 ? hi : std::min(last, hi);
  }
  di::MediaSource input(options.input, options.camera);
  PictureStream stream(input, options.pictures, options.bob_filter);
  std::int64_t total = input.count();
  if (total > 0 && last >= 0) total = std::min(total, last + 1);
  if (total > 0 && first > 0) total = std::max<std::int64_t>(1, total - first);
  ProgressBar bar("segment " + name, std::max<std::int64_t>(1, total), log);
  std::vector<Picture> pictures;
  double area_sum = 0;
  std::int64_t selected_done = 0;
  while (stream.Next(pictures, first, last)) {
    for (const Picture& p : pictures) {
      const std::int64_t number = frames ? p.frame : 2 * p.frame + p.field;
      const std::vector<std::int64_t>* outputs = nullptr;
      if (selected) {
        auto it = options.select.find(number);
        if (it == options.select.end()) continue;
        outputs = &it->second;
      }
      cv::Mat mask;
      try {
        mask = segmenters[static_cast<std::size_t>(p.parity)]->Apply(p.bgr);
      } catch (const std::invalid_argument& e) {
        throw InputError(input.where(), fmt::format("frame {}", p.frame), e.what());
      }
      const int area = cv::countNonZero(mask);
      if (selected) {
        // PNG-encode once, write the bytes under every output number.
        std::vector<unsigned char> bytes;
        if (!cv::imencode(".png", mask, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1}))
          throw InputError(input.where(), fmt::format("frame {}", p.frame), "cannot encode the mask");
        for (std::int64_t out : *outputs) {
          const std::string png = (mask_dir / fmt::format("frame_{:06}.png", out)).string();
          std::ofstream f(png, std::ios::binary);
          f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
          if (!f.flush()) throw InputError(png, "", "cannot write");
          csv << out << ',' << number << ',' << p.frame << ',' << p.field << ',' << area << '\n';
          area_sum += area;
          ++summary.masks;
          summary.empty_masks += area == 0 ? 1 : 0;
          if (options.on_mask) options.on_mask(out);
        }
        ++selected_done;
        continue;
      }
      const std::string file = folders ? fmt::format("{}_{:06}.png", frames ? "frame" : "field", number)
                                       : fmt::format("{}_{:06}.png", options.camera, number);
      const std::string png = (mask_dir / file).string();
      if (!cv::imwrite(png, mask, {cv::IMWRITE_PNG_COMPRESSION, 1})) throw InputError(png, "", "cannot write");
      if (frames)
        csv << p.frame << ',' << area << '\n';
      else
        csv << number << ',' << p.frame << ',' << p.field << ',' << area << '\n';
      area_sum += area;
      ++summary.masks;
      summary.empty_masks += area == 0 ? 1 : 0;
      if (options.on_mask) options.on_mask(number);
    }
    if (!pictures.empty()) bar.Advance();
  }
  bar.Finish();
  if (!csv.flush()) throw InputError(csv_path, "", "write failed");
  if (stream.frames_seen() == 0)
    throw InputError(input.where(), "frames",
                     first >= 0 || last >= 0 ? "no frame in the range" : "no frame in the input");
  if (selected && selected_done < static_cast<std::int64_t>(options.select.size()))
    throw InputError(input.where(), fmt::format("picture {}", options.select.rbegin()->first),
                     fmt::format("{} of the {} pictures asked for are not in the input",
                                 static_cast<std::int64_t>(options.select.size()) - selected_done, options.select.size()));
  summary.mean_area_px = summary.masks > 0 ? area_sum / static_cast<double>(summary.masks) : 0;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace swimcap::processing::segment

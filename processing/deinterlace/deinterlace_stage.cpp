#include "processing/deinterlace/deinterlace_stage.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/camera.h"
#include "processing/deinterlace/deinterlace.h"
#include "processing/deinterlace/media_source.h"
#include "processing/io/input_error.h"
#include "processing/io/progress.h"
#include "processing/timing/frame_sets.h"

namespace swimcap::processing::deinterlace {

namespace fs = std::filesystem;

const char* FieldModeName(FieldMode mode) {
  switch (mode) {
    case FieldMode::kFieldNative: return "field-native";
    case FieldMode::kYadif: return "yadif";
    case FieldMode::kBwdif: return "bwdif";
    case FieldMode::kWeave: return "weave";
  }
  return "?";
}

FieldMode ParseFieldMode(const std::string& name) {
  if (name == "field-native") return FieldMode::kFieldNative;
  if (name == "yadif") return FieldMode::kYadif;
  if (name == "bwdif") return FieldMode::kBwdif;
  if (name == "weave") return FieldMode::kWeave;
  throw OptionsError("mode", fmt::format("expected field-native, yadif, bwdif or weave, got '{}'", name));
}

void DeinterlaceStageOptions::Check() const {
  if (input.empty()) throw OptionsError("input", "required");
  if (out_dir.empty()) throw OptionsError("out", "required");
  if (first_frame >= 0 && last_frame >= 0 && last_frame < first_frame)
    throw OptionsError("frames", fmt::format("last frame {} before the first {}", last_frame, first_frame));
  if (field_order == capture::FieldOrder::kProgressive && mode != FieldMode::kWeave)
    throw OptionsError("field-order", "progressive: there are no fields to separate (use --mode weave)");
  if (!output_name.empty() && (output_name.find('/') != std::string::npos || output_name == "." || output_name == ".."))
    throw OptionsError("output-name", fmt::format("'{}' is not a folder name", output_name));
  if (!output_name.empty() && cameras.size() > 1) throw OptionsError("output-name", "needs one camera, not several");
  timing.Check();
}

namespace {

struct FieldTimeKey {
  std::int64_t frame;
  int field;
  bool operator<(const FieldTimeKey& o) const { return frame != o.frame ? frame < o.frame : field < o.field; }
};

/// Field times of one camera of a node folder, as the timing stage makes them.
std::map<FieldTimeKey, std::int64_t> FieldTimesOf(const std::string& node_dir, const std::string& camera,
                                                  const timing::TimingOptions& options) {
  std::map<FieldTimeKey, std::int64_t> out;
  for (const timing::CameraTimeline& t : timing::ReadTakeTimelines(node_dir)) {
    if (t.name != camera) continue;
    for (const timing::FieldTime& f : timing::FieldTimes(t, options)) out[{f.frame, f.field}] = f.time.ns();
  }
  return out;
}

class PictureWriter {
 public:
  PictureWriter(const fs::path& dir, bool gray, std::map<FieldTimeKey, std::int64_t> times)
      : dir_(dir), gray_(gray), times_(std::move(times)), csv_path_((dir / "fields.csv").string()), csv_(csv_path_) {
    if (!csv_) throw InputError(csv_path_, "", "cannot write");
    csv_ << "picture,frame,field,parity,row_offset,width,height,session_ns\n";
  }

  /// `field` 0/1 in time order, `parity` kTop/kBottom or kFrame for whole frames.
  void Write(const cv::Mat& bgr, std::int64_t frame, int field, Field parity, bool is_field) {
    const std::int64_t picture = is_field ? 2 * frame + field : frame;
    const fs::path path = dir_ / fmt::format("{}_{:06}.png", is_field ? "field" : "frame", picture);
    cv::Mat out = bgr;
    if (gray_) cv::cvtColor(bgr, out, cv::COLOR_BGR2GRAY);
    if (!cv::imwrite(path.string(), out, {cv::IMWRITE_PNG_COMPRESSION, 1}))
      throw InputError(path.string(), "", "cannot write");
    const char* parity_name = parity == Field::kTop ? "top" : parity == Field::kBottom ? "bottom" : "frame";
    const int offset = parity == Field::kBottom ? 1 : 0;
    std::string time;
    if (auto it = times_.find({frame, field}); it != times_.end()) time = std::to_string(it->second);
    csv_ << fmt::format("{},{},{},{},{},{},{},{}\n", picture, frame, field, parity_name, offset, out.cols, out.rows, time);
    ++pictures_;
    width_ = out.cols, height_ = out.rows;
  }
  void Close() {
    if (!csv_.flush()) throw InputError(csv_path_, "", "write failed");
  }
  std::int64_t pictures() const { return pictures_; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  fs::path dir_;
  bool gray_;
  std::map<FieldTimeKey, std::int64_t> times_;
  std::string csv_path_;
  std::ofstream csv_;
  std::int64_t pictures_ = 0;
  int width_ = 0, height_ = 0;
};

bool InRange(const DeinterlaceStageOptions& o, std::int64_t frame) {
  return (o.first_frame < 0 || frame >= o.first_frame) && (o.last_frame < 0 || frame <= o.last_frame);
}

DeinterlaceCameraSummary RunCamera(const DeinterlaceStageOptions& o, const std::string& camera, std::FILE* log) {
  MediaSource source(o.input, camera, o.field_order);
  DeinterlaceCameraSummary summary;
  summary.camera = o.output_name.empty() ? camera : o.output_name;
  summary.field_order = source.field_order();
  if (source.field_order() == capture::FieldOrder::kUnknown)
    throw InputError(source.where(), "field_order",
                     "unknown field order: the stream does not say; give it (--field-order bottom-first|top-first)");
  const fs::path dir = fs::path(o.out_dir) / summary.camera;
  fs::create_directories(dir);
  PictureWriter writer(dir, o.gray,
                       source.from_take() ? FieldTimesOf(o.input, camera, o.timing) : std::map<FieldTimeKey, std::int64_t>{});
  const bool fields = source.interlaced() && o.mode != FieldMode::kWeave;
  const bool bob = fields && (o.mode == FieldMode::kYadif || o.mode == FieldMode::kBwdif);
  std::pair<Field, Field> order{Field::kFrame, Field::kFrame};
  if (fields) order = FieldsInTimeOrder(source.field_order());
  // Selected pictures: the media frames holding them.
  std::set<std::int64_t> wanted_frames;
  for (std::int64_t p : o.pictures) wanted_frames.insert(fields ? p / 2 : p);
  const bool selected = !o.pictures.empty();
  const auto wanted = [&](std::int64_t frame, std::int64_t picture) {
    return InRange(o, frame) && (!selected || o.pictures.count(picture) > 0);
  };
  const auto near_wanted = [&](std::int64_t frame) {
    if (!selected) return true;
    auto it = wanted_frames.lower_bound(frame - 1);
    return it != wanted_frames.end() && *it <= frame + 1;
  };
  const std::int64_t last_wanted = selected ? *wanted_frames.rbegin() : -1;
  const auto write = [&](const cv::Mat& bgr, std::int64_t frame, int field, Field parity, bool is_field) {
    if (!wanted(frame, is_field ? 2 * frame + field : frame)) return;
    writer.Write(bgr, frame, field, parity, is_field);
    if (o.on_picture) o.on_picture();
  };

  std::int64_t total = source.count();
  if (total > 0 && o.last_frame >= 0) total = std::min(total, o.last_frame + 1);
  if (total > 0 && o.first_frame > 0) total = std::max<std::int64_t>(1, total - o.first_frame);
  ProgressBar bar(fmt::format("deinterlace {} ({})", summary.camera, fields ? FieldModeName(o.mode) : "frames"),
                  std::max<std::int64_t>(1, total), log);
  std::unique_ptr<Bobber> bobber;
  std::vector<std::int64_t> pushed;  // media index of every frame pushed into the bobber
  std::size_t fields_out = 0;        // bobbed fields received so far
  const auto take_bobbed = [&](std::vector<cv::Mat> out) {
    for (cv::Mat& f : out) {
      const std::int64_t frame = pushed[fields_out / 2];
      const int k = static_cast<int>(fields_out % 2);
      ++fields_out;
      write(f, frame, k, k == 0 ? order.first : order.second, true);
    }
  };
  MediaFrame frame;
  while (source.Next(frame)) {
    const bool in = InRange(o, frame.index);
    // Bobbing: one frame of context either side of the range.
    const bool context = bob && !in && ((o.first_frame >= 0 && frame.index == o.first_frame - 1) ||
                                        (o.last_frame >= 0 && frame.index == o.last_frame + 1));
    if (!in && !context) {
      if (o.last_frame >= 0 && frame.index > o.last_frame + 1) break;
      continue;
    }
    if (selected && frame.index > last_wanted + 1) break;
    if (in) ++summary.frames;
    try {
      if (bob) {
        if (near_wanted(frame.index)) {
          if (!bobber)
            bobber = std::make_unique<Bobber>(o.mode == FieldMode::kYadif ? Filter::kYadif : Filter::kBwdif,
                                              frame.bgr.cols, frame.bgr.rows, CV_8UC3, source.field_order());
          pushed.push_back(frame.index);
          take_bobbed(bobber->Push(frame.bgr));
        }
      } else if (fields) {
        write(ExtractField(frame.bgr, order.first), frame.index, 0, order.first, true);
        write(ExtractField(frame.bgr, order.second), frame.index, 1, order.second, true);
      } else {
        write(frame.bgr, frame.index, 0, Field::kFrame, false);
      }
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      throw InputError(source.where(), fmt::format("frame {}", frame.index), e.what());
    }
    if (in) bar.Advance();
  }
  if (bobber) take_bobbed(bobber->Flush());
  bar.Finish();
  writer.Close();
  if (summary.frames == 0)
    throw InputError(source.where(), "frames",
                     o.first_frame >= 0 || o.last_frame >= 0 ? "no frame in the range" : "no frame in the media");
  if (selected && writer.pictures() < static_cast<std::int64_t>(o.pictures.size()))
    throw InputError(source.where(), "pictures",
                     fmt::format("{} of the {} pictures asked for are not in the media (or not in the frame range)",
                                 static_cast<std::int64_t>(o.pictures.size()) - writer.pictures(), o.pictures.size()));
  summary.pictures = writer.pictures();
  summary.width = writer.width();
  summary.height = writer.height();
  return summary;
}

}  // namespace

DeinterlaceStageSummary RunDeinterlaceStage(const DeinterlaceStageOptions& options, std::FILE* log) {
  options.Check();
  const auto t0 = std::chrono::steady_clock::now();
  DeinterlaceStageSummary summary;
  summary.mode = options.mode;
  std::vector<std::string> cameras = options.cameras;
  if (MediaSource::IsNodeFolder(options.input)) {
    if (cameras.empty()) {
      for (const timing::CameraTimeline& t : timing::ReadTakeTimelines(options.input)) cameras.push_back(t.name);
    }
  } else {
    if (cameras.size() > 1) throw OptionsError("cameras", "a video file is one camera: give at most one name");
    if (cameras.empty()) cameras.push_back(fs::path(options.input).stem().string());
  }
  fs::create_directories(options.out_dir);
  if (!options.rig_path.empty()) {
    Result<Rig> rig = ReadRigFile(options.rig_path);
    if (!rig) throw InputError(options.rig_path, "", rig.error().message);
    for (Field f : {Field::kTop, Field::kBottom}) {
      Rig field_rig = *rig;
      for (CameraModel& c : field_rig.cameras) c = c.ForField(f);
      const std::string path =
          (fs::path(options.out_dir) / (f == Field::kTop ? "rig_top.yaml" : "rig_bottom.yaml")).string();
      if (Status s = WriteRigFile(field_rig, path); !s) throw InputError(path, "", s.error().message);
    }
  }
  for (const std::string& camera : cameras) summary.cameras.push_back(RunCamera(options, camera, log));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace swimcap::processing::deinterlace

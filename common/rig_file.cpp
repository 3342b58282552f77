// Rig files: OpenCV YAML through cv::FileStorage (docs/file-formats.md "Rig file").
//
// The reader walks cv::FileNode trees itself instead of `node >> cv::Mat`: that way a
// matrix of the wrong shape or type is reported with the camera and field named, and a
// hostile "rows: 1000000000" never reaches an allocation.
#include <cmath>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/SVD>
#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>

#include "common/atomic_file.h"
#include "common/camera.h"

namespace swimcap {
namespace {

constexpr int kRigFormatVersion = 1;
constexpr int kMaxImageSide = 65535;
// A rotation further than this from orthonormal (max |R^T R - I| entry) is rejected;
// closer than this but further than kOrthonormalExact it is snapped to the nearest
// rotation (files typed or exported with ~9 significant digits).
constexpr double kOrthonormalTolerance = 1e-6;
constexpr double kOrthonormalExact = 1e-12;

const char* NodeTypeName(const cv::FileNode& node) {
  if (node.empty() || node.isNone()) return "nothing";
  if (node.isInt()) return "an integer";
  if (node.isReal()) return "a real number";
  if (node.isString()) return "a string";
  if (node.isSeq()) return "a sequence";
  if (node.isMap()) return "a map";
  return "an unknown node type";
}

/// Where in the file a value sits: "rig.yaml: camera 'left': field 'camera_matrix'".
class Context {
 public:
  explicit Context(std::string source) : source_(std::move(source)) {}
  void SetCamera(std::string camera) { camera_ = std::move(camera); }

  Error Fail(const std::string& field, const std::string& message) const {
    std::string where = source_;
    if (!camera_.empty()) where += ": camera " + camera_;
    if (!field.empty()) where += ": field '" + field + "'";
    return Error{ErrorCode::kInvalidArgument, where + ": " + message};
  }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
  std::string camera_;
};

Result<double> ReadNumber(const cv::FileNode& node, const Context& ctx, const std::string& field) {
  if (!node.isInt() && !node.isReal())
    return ctx.Fail(field, std::string("expected a number, got ") + NodeTypeName(node));
  const double value = node.isInt() ? static_cast<double>(static_cast<int>(node)) : node.real();
  if (!std::isfinite(value)) return ctx.Fail(field, "must be finite, got " + std::to_string(value));
  return value;
}

Result<int> ReadImageSide(const cv::FileNode& map, const Context& ctx, const std::string& field) {
  const cv::FileNode node = map[field];
  if (node.empty() || node.isNone()) return ctx.Fail(field, "missing");
  if (!node.isInt()) return ctx.Fail(field, std::string("expected an integer, got ") + NodeTypeName(node));
  const int value = static_cast<int>(node);
  if (value <= 0 || value > kMaxImageSide)
    return ctx.Fail(field, fmt::format("must be in [1, {}] pixels, got {}", kMaxImageSide, value));
  return value;
}

/// A !!opencv-matrix of exactly rows x cols (or cols x rows when `either_orientation`, for
/// vectors written as rows or columns by different tools), row-major values.
Result<std::vector<double>> ReadMatrix(const cv::FileNode& map, const Context& ctx,
                                       const std::string& field, int rows, int cols,
                                       bool either_orientation) {
  const cv::FileNode node = map[field];
  if (node.empty() || node.isNone()) return ctx.Fail(field, "missing");
  const std::string expected = fmt::format("a {}x{} !!opencv-matrix", rows, cols);
  if (!node.isMap())
    return ctx.Fail(field, "expected " + expected + ", got " + NodeTypeName(node));
  const cv::FileNode rows_node = node["rows"], cols_node = node["cols"];
  const cv::FileNode dt_node = node["dt"], data_node = node["data"];
  if (!rows_node.isInt() || !cols_node.isInt() || !dt_node.isString() || !data_node.isSeq())
    return ctx.Fail(field, "expected " + expected + " (a map with integer rows and cols, string dt "
                    "and a data sequence)");
  const int file_rows = static_cast<int>(rows_node), file_cols = static_cast<int>(cols_node);
  const bool same = file_rows == rows && file_cols == cols;
  const bool transposed = either_orientation && file_rows == cols && file_cols == rows;
  if (!same && !transposed)
    return ctx.Fail(field, fmt::format("expected {}, got {}x{}", expected, file_rows, file_cols));
  const std::string dt = dt_node.string();
  if (dt != "d" && dt != "f" && dt != "i")
    return ctx.Fail(field, "dt must be 'd', 'f' or 'i', got '" + dt + "'");
  if (data_node.size() != static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols))
    return ctx.Fail(field, fmt::format("data has {} values, {}x{} needs {}", data_node.size(),
                                       file_rows, file_cols, rows * cols));
  std::vector<double> values;
  values.reserve(data_node.size());
  for (std::size_t i = 0; i < data_node.size(); ++i) {
    auto value = ReadNumber(data_node[static_cast<int>(i)], ctx, fmt::format("{}.data[{}]", field, i));
    if (!value) return value.error();
    values.push_back(*value);
  }
  return values;
}

/// A flow sequence of three numbers, [x, y, z].
Result<Eigen::Vector3d> ReadVector3(const cv::FileNode& map, const Context& ctx,
                                    const std::string& field) {
  const cv::FileNode node = map[field.substr(field.rfind('.') + 1)];
  if (node.empty() || node.isNone()) return ctx.Fail(field, "missing");
  if (!node.isSeq() || node.size() != 3)
    return ctx.Fail(field, std::string("expected a sequence of 3 numbers [x, y, z], got ") +
                               (node.isSeq() ? std::to_string(node.size()) + " values" : NodeTypeName(node)));
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    auto value = ReadNumber(node[i], ctx, fmt::format("{}[{}]", field, i));
    if (!value) return value.error();
    out[i] = *value;
  }
  return out;
}

Result<CameraModel> ReadCamera(const cv::FileNode& node, int index, Context& ctx) {
  ctx.SetCamera(fmt::format("#{}", index));
  if (!node.isMap()) return ctx.Fail("", std::string("expected a map, got ") + NodeTypeName(node));
  CameraModel camera;
  const cv::FileNode name = node["name"];
  if (name.empty() || name.isNone()) return ctx.Fail("name", "missing");
  if (!name.isString()) return ctx.Fail("name", std::string("expected a string, got ") + NodeTypeName(name));
  camera.name = name.string();
  if (camera.name.empty()) return ctx.Fail("name", "must not be empty");
  for (const char c : camera.name) {
    if (c == '/' || static_cast<unsigned char>(c) < 0x20)
      return ctx.Fail("name", "must not contain '/' or control characters (it names files)");
  }
  // OpenCV's FileStorage writer takes a string that starts with one of these for the start
  // or end of a map or sequence (a rig accepted with one could not be written; fuzz_rig).
  if (std::string_view("{}[]").find(camera.name.front()) != std::string_view::npos)
    return ctx.Fail("name", "must not start with '{', '}', '[' or ']'");
  ctx.SetCamera("'" + camera.name + "'");

  Intrinsics& in = camera.intrinsics;
  SWIMCAP_ASSIGN_OR_RETURN(in.width, ReadImageSide(node, ctx, "image_width"));
  SWIMCAP_ASSIGN_OR_RETURN(in.height, ReadImageSide(node, ctx, "image_height"));

  SWIMCAP_ASSIGN_OR_RETURN(const std::vector<double> k,
                           ReadMatrix(node, ctx, "camera_matrix", 3, 3, false));
  in.fx = k[0];
  in.cx = k[2];
  in.fy = k[4];
  in.cy = k[5];
  if (!(in.fx > 0) || !(in.fy > 0))
    return ctx.Fail("camera_matrix", fmt::format("focal lengths must be positive, got fx={} fy={}",
                                                 in.fx, in.fy));
  if (k[1] != 0) return ctx.Fail("camera_matrix", fmt::format("skew must be 0, got {}", k[1]));
  if (k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
    return ctx.Fail("camera_matrix", "must have the form [fx 0 cx; 0 fy cy; 0 0 1]");

  SWIMCAP_ASSIGN_OR_RETURN(const std::vector<double> d,
                           ReadMatrix(node, ctx, "distortion_coefficients", 1, 5, true));
  in.k1 = d[0];
  in.k2 = d[1];
  in.p1 = d[2];
  in.p2 = d[3];
  in.k3 = d[4];

  SWIMCAP_ASSIGN_OR_RETURN(const std::vector<double> r,
                           ReadMatrix(node, ctx, "cam_from_world_rotation", 3, 3, false));
  Eigen::Matrix3d rotation;
  rotation << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  const double orthonormal_error =
      (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormal_error > kOrthonormalTolerance)
    return ctx.Fail("cam_from_world_rotation",
                    fmt::format("not a rotation: max |R^T R - I| = {:.3g} (tolerance {:g})",
                                orthonormal_error, kOrthonormalTolerance));
  if (rotation.determinant() < 0)
    return ctx.Fail("cam_from_world_rotation", "not a rotation: determinant is -1 (a reflection)");
  if (orthonormal_error > kOrthonormalExact) {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
    rotation = svd.matrixU() * svd.matrixV().transpose();
  }
  camera.cam_from_world.rotation = rotation;

  SWIMCAP_ASSIGN_OR_RETURN(const std::vector<double> t,
                           ReadMatrix(node, ctx, "cam_from_world_translation", 3, 1, true));
  camera.cam_from_world.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  return camera;
}

Result<Rig> ReadRig(const cv::FileStorage& fs, Context& ctx) {
  const cv::FileNode root = fs.root();
  if (!root.isMap()) return ctx.Fail("", std::string("expected a map at the top level, got ") + NodeTypeName(root));
  const cv::FileNode version = root["rig_format_version"];
  if (!version.empty() && !version.isNone()) {
    if (!version.isInt() || static_cast<int>(version) != kRigFormatVersion)
      return ctx.Fail("rig_format_version",
                      fmt::format("this build reads version {}, the file says {}", kRigFormatVersion,
                                  version.isInt() ? std::to_string(static_cast<int>(version))
                                                  : std::string(NodeTypeName(version))));
  }
  const cv::FileNode cameras = root["cameras"];
  if (cameras.empty() || cameras.isNone()) return ctx.Fail("cameras", "missing");
  if (!cameras.isSeq()) return ctx.Fail("cameras", std::string("expected a sequence, got ") + NodeTypeName(cameras));
  if (cameras.size() == 0) return ctx.Fail("cameras", "a rig needs at least one camera");

  Rig rig;
  std::set<std::string> names;
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    SWIMCAP_ASSIGN_OR_RETURN(CameraModel camera, ReadCamera(cameras[static_cast<int>(i)],
                                                            static_cast<int>(i), ctx));
    if (!names.insert(camera.name).second)
      return ctx.Fail("name", fmt::format("duplicate camera name (camera #{} has it too)",
                                          rig.Find(camera.name) - rig.cameras.data()));
    rig.cameras.push_back(std::move(camera));
  }
  ctx.SetCamera("");

  const cv::FileNode volume = root["volume"];
  if (!volume.empty() && !volume.isNone()) {
    if (!volume.isMap()) return ctx.Fail("volume", std::string("expected a map with min and max, got ") + NodeTypeName(volume));
    SWIMCAP_ASSIGN_OR_RETURN(const Eigen::Vector3d min, ReadVector3(volume, ctx, "volume.min"));
    SWIMCAP_ASSIGN_OR_RETURN(const Eigen::Vector3d max, ReadVector3(volume, ctx, "volume.max"));
    if (!(min.array() < max.array()).all())
      return ctx.Fail("volume", "min must be below max on every axis");
    rig.volume = Eigen::AlignedBox3d(min, max);
  }
  return rig;
}

void WriteMatrix(cv::FileStorage& fs, const std::string& name, const double* values, int rows, int cols) {
  cv::Mat m(rows, cols, CV_64F);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m.at<double>(r, c) = values[r * cols + c];
  fs << name << m;
}

// OpenCV 4.6's YAML parser loops forever when a document's root collection ends before
// the end of the text and a '-' that does not start "---" follows (YAMLParser::parse():
// with first == false neither branch advances ptr; found by fuzz_rig). That needs a root
// that starts on the "---" line or indented, a flow-style root, or content after "...".
// Rig files never need those, so they are rejected here, before OpenCV sees the text.
// XML and JSON are not accepted either (rig files are YAML; less parser surface).
//
// Control characters are refused for the same reason: OpenCV skips a '\r' or a tab where
// this check would see content (a line "\r--" is a root '-' to OpenCV; found by
// fuzz_rig). Rig files are plain text: '\r' only ends a line (CRLF), no tabs (YAML forbids
// them for indentation), no other control bytes.
std::optional<Error> CheckYamlShape(const std::string& text, const Context& ctx) {
  if (text.find('\0') != std::string::npos) return ctx.Fail("", "contains NUL bytes (not a text file)");
  {
    int line_number = 1;
    for (std::size_t i = 0; i < text.size(); ++i) {
      const unsigned char c = static_cast<unsigned char>(text[i]);
      if (c == '\n') {
        ++line_number;
        continue;
      }
      const bool crlf = c == '\r' && (i + 1 == text.size() || text[i + 1] == '\n');
      if ((c < 0x20 && !crlf) || c == 0x7f) {
        return Error{ErrorCode::kInvalidArgument,
                     fmt::format("{}:{}: control character 0x{:02x} (rig files are plain text; "
                                 "indent with spaces, no tabs)",
                                 ctx.source(), line_number, static_cast<unsigned>(c))};
      }
    }
  }
  enum class State { kBeforeContent, kContent, kAfterEnd } state = State::kBeforeContent;
  std::size_t begin = 0;
  for (int line_number = 1; begin < text.size(); ++line_number) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(' ');
    const bool blank = first == std::string::npos || line[first] == '#';
    const auto fail = [&](const std::string& message) {
      return Error{ErrorCode::kInvalidArgument,
                   fmt::format("{}:{}: {}", ctx.source(), line_number, message)};
    };
    // A document marker ('---', '...') alone on its line, or followed by a comment.
    const auto marker_alone = [&] {
      const std::size_t rest = line.find_first_not_of(' ', 3);
      return rest == std::string::npos || line[rest] == '#';
    };
    // OpenCV 4.6's parser loops forever on a '-' after a '...' on the same line (fuzz_rig).
    const bool end_marker = line.rfind("...", 0) == 0;
    if (end_marker && !marker_alone()) return fail("nothing may follow '...' on its line");
    switch (state) {
      case State::kBeforeContent:
        if (blank) continue;
        if (line[0] == '%') continue;  // directive, e.g. %YAML:1.0
        if (line.rfind("<?xml", 0) == 0 || line[first] == '{' || line[first] == '[')
          return fail("rig files are YAML with a block map at the top level (no XML, JSON or flow style)");
        if (line.rfind("---", 0) == 0) {
          if (!marker_alone()) return fail("nothing may follow '---' on its line");
          continue;
        }
        // '...' ends a document that never began: nothing may follow it (OpenCV 4.6's
        // parser loops forever on "---", "...", then a "-" line; found by fuzz_rig).
        if (end_marker) {
          state = State::kAfterEnd;
          continue;
        }
        if (first != 0) return fail("top-level keys must start in column 1");
        state = State::kContent;
        break;
      case State::kContent:
        if (end_marker) state = State::kAfterEnd;
        break;
      case State::kAfterEnd:
        if (!blank) return fail("only one YAML document is allowed (content after '...')");
        break;
    }
  }
  return std::nullopt;
}

// OpenCV 4.6's FileStorage::Impl::parseError passes its arguments to cv::error() in the
// wrong order: e.err holds the parser function's name and e.func holds
// "<name or buffer>(<line>): <message>". Take the line and message from the last
// "(N): " so the error reads "rig.yaml:12: malformed file: Missing ':'".
Error ParseFailure(const cv::Exception& e, const Context& ctx) {
  if (e.code == cv::Error::StsParseError) {
    const std::string& text = e.func;
    for (std::size_t close = text.rfind("): "); close != std::string::npos && close > 0;
         close = text.rfind("): ", close - 1)) {
      const std::size_t open = text.rfind('(', close);
      if (open == std::string::npos) break;
      const std::string digits = text.substr(open + 1, close - open - 1);
      if (!digits.empty() && digits.size() < 10 &&
          digits.find_first_not_of("0123456789") == std::string::npos) {
        return Error{ErrorCode::kInvalidArgument, ctx.source() + ":" + digits +
                                                      ": malformed file: " + text.substr(close + 3)};
      }
      if (close == 0) break;
    }
  }
  return ctx.Fail("", "malformed file: " + e.err);
}

}  // namespace

Result<Rig> ReadRigFromString(const std::string& contents, const std::string& source_name) {
  Context ctx(source_name);
  if (contents.find_first_not_of(" \t\r\n") == std::string::npos) return ctx.Fail("", "file is empty");
  if (auto shape = CheckYamlShape(contents, ctx)) return *shape;
  try {
    cv::FileStorage fs(contents, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    if (!fs.isOpened()) return ctx.Fail("", "not a YAML, XML or JSON file OpenCV can read");
    return ReadRig(fs, ctx);
  } catch (const cv::Exception& e) {
    return ParseFailure(e, ctx);
  } catch (const std::exception& e) {
    return ctx.Fail("", std::string("cannot read: ") + e.what());
  }
}

Result<Rig> ReadRigFile(const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(const std::string contents, ReadFileToString(path));
  return ReadRigFromString(contents, path);
}

Result<std::string> WriteRigToString(const Rig& rig) {
  try {
    cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    fs << "rig_format_version" << kRigFormatVersion;
    fs << "cameras" << "[";
    for (const CameraModel& camera : rig.cameras) {
      const Intrinsics& in = camera.intrinsics;
      fs << "{";
      fs << "name" << camera.name;
      fs << "image_width" << in.width << "image_height" << in.height;
      const double k[9] = {in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1};
      WriteMatrix(fs, "camera_matrix", k, 3, 3);
      const double d[5] = {in.k1, in.k2, in.p1, in.p2, in.k3};
      WriteMatrix(fs, "distortion_coefficients", d, 1, 5);
      const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = camera.cam_from_world.rotation;
      WriteMatrix(fs, "cam_from_world_rotation", r.data(), 3, 3);
      WriteMatrix(fs, "cam_from_world_translation", camera.cam_from_world.translation.data(), 3, 1);
      fs << "}";
    }
    fs << "]";
    if (rig.volume) {
      const Eigen::Vector3d& min = rig.volume->min();
      const Eigen::Vector3d& max = rig.volume->max();
      fs << "volume" << "{";
      fs << "min" << "[:" << min.x() << min.y() << min.z() << "]";
      fs << "max" << "[:" << max.x() << max.y() << max.z() << "]";
      fs << "}";
    }
    std::string text = fs.releaseAndGetString();
    // Never write what the reader would reject (zero focal length, duplicate names, ...):
    // the error names the camera and field exactly as reading the file would.
    if (auto check = ReadRigFromString(text, "rig to write"); !check) return check.error();
    return text;
  } catch (const cv::Exception& e) {
    return MakeError(ErrorCode::kInternal, "writing rig YAML: {}", e.err);
  }
}

Status WriteRigFile(const Rig& rig, const std::string& path) {
  SWIMCAP_ASSIGN_OR_RETURN(const std::string text, WriteRigToString(rig));
  return WriteFileAtomically(path, text);
}

}  // namespace swimcap

#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "common/atomic_file.h"
#include "common/camera.h"

namespace swimcap {
namespace {

using ::testing::HasSubstr;

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("swimcap-rig-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  static inline int counter_ = 0;
  std::filesystem::path path_;
};

Rig RandomRig(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Rig rig;
  const char* names[] = {"uw_left", "cam 2", "7"};
  for (const char* name : names) {
    CameraModel c;
    c.name = name;
    c.intrinsics.width = 720;
    c.intrinsics.height = 576;
    c.intrinsics.fx = 800 + 100 * u(rng);
    c.intrinsics.fy = 810 + 100 * u(rng);
    c.intrinsics.cx = 360 + 10 * u(rng);
    c.intrinsics.cy = 288 + 10 * u(rng);
    c.intrinsics.k1 = 0.1 * u(rng);
    c.intrinsics.k2 = 0.01 * u(rng);
    c.intrinsics.k3 = 0.001 * u(rng);
    c.intrinsics.p1 = 0.001 * u(rng);
    c.intrinsics.p2 = 0.001 * u(rng);
    c.cam_from_world = Rigid3::FromRotationVector(Eigen::Vector3d(u(rng), u(rng), u(rng)),
                                                  Eigen::Vector3d(u(rng), u(rng), 3 + u(rng)));
    rig.cameras.push_back(c);
  }
  rig.volume = Eigen::AlignedBox3d(Eigen::Vector3d(-1.035, -0.535, -1.4),
                                   Eigen::Vector3d(1.035, 0.535, 0));
  return rig;
}

void ExpectSameRig(const Rig& a, const Rig& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (std::size_t i = 0; i < a.cameras.size(); ++i) {
    const CameraModel& x = a.cameras[i];
    const CameraModel& y = b.cameras[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.intrinsics.width, y.intrinsics.width);
    EXPECT_EQ(x.intrinsics.height, y.intrinsics.height);
    // OpenCV writes doubles with 17 significant digits: the round trip is exact.
    EXPECT_EQ(x.intrinsics.fx, y.intrinsics.fx);
    EXPECT_EQ(x.intrinsics.fy, y.intrinsics.fy);
    EXPECT_EQ(x.intrinsics.cx, y.intrinsics.cx);
    EXPECT_EQ(x.intrinsics.cy, y.intrinsics.cy);
    EXPECT_EQ(x.intrinsics.OpenCvDistortion(), y.intrinsics.OpenCvDistortion());
    EXPECT_EQ(x.cam_from_world.rotation, y.cam_from_world.rotation);
    EXPECT_EQ(x.cam_from_world.translation, y.cam_from_world.translation);
  }
  ASSERT_EQ(a.volume.has_value(), b.volume.has_value());
  if (a.volume) {
    EXPECT_EQ(a.volume->min(), b.volume->min());
    EXPECT_EQ(a.volume->max(), b.volume->max());
  }
}

TEST(RigFile, RoundTrip) {
  std::mt19937_64 rng(11);
  const Rig rig = RandomRig(rng);
  TempDir dir;
  const std::string path = dir.File("rig.yaml");
  ASSERT_TRUE(WriteRigFile(rig, path).ok());
  auto back = ReadRigFile(path);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  ExpectSameRig(rig, *back);

  Rig no_volume = rig;
  no_volume.volume.reset();
  ASSERT_TRUE(WriteRigFile(no_volume, path).ok());
  back = ReadRigFile(path);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  ExpectSameRig(no_volume, *back);
  // The atomic write leaves no temporary files behind.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(std::filesystem::path(path).parent_path()),
                          std::filesystem::directory_iterator()),
            1);
}

TEST(RigFile, PlainOpenCvReadsTheWrittenFile) {
  std::mt19937_64 rng(12);
  const Rig rig = RandomRig(rng);
  TempDir dir;
  const std::string path = dir.File("rig.yaml");
  ASSERT_TRUE(WriteRigFile(rig, path).ok());
  cv::FileStorage fs(path, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  const cv::FileNode camera = fs["cameras"][1];
  EXPECT_EQ(camera["name"].string(), "cam 2");
  cv::Mat k, d, r, t;
  camera["camera_matrix"] >> k;
  camera["distortion_coefficients"] >> d;
  camera["cam_from_world_rotation"] >> r;
  camera["cam_from_world_translation"] >> t;
  ASSERT_EQ(k.type(), CV_64F);
  ASSERT_EQ(k.rows, 3);
  ASSERT_EQ(k.cols, 3);
  const Intrinsics& in = rig.cameras[1].intrinsics;
  EXPECT_EQ(k.at<double>(0, 0), in.fx);
  EXPECT_EQ(k.at<double>(1, 1), in.fy);
  EXPECT_EQ(k.at<double>(0, 2), in.cx);
  EXPECT_EQ(k.at<double>(1, 2), in.cy);
  EXPECT_EQ(k.at<double>(2, 2), 1.0);
  ASSERT_EQ(d.total(), 5u);
  EXPECT_EQ(d.at<double>(0, 2), in.p1);
  EXPECT_EQ(d.at<double>(0, 4), in.k3);
  ASSERT_EQ(r.rows, 3);
  EXPECT_EQ(r.at<double>(1, 2), rig.cameras[1].cam_from_world.rotation(1, 2));
  ASSERT_EQ(t.rows, 3);
  EXPECT_EQ(t.at<double>(2, 0), rig.cameras[1].cam_from_world.translation.z());
}

TEST(RigFile, ReadsMatricesWrittenByOpenCvItself) {
  // A file produced by plain cv::FileStorage, as a calibration script would: float
  // matrices, distortion as a column, no version key.
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "cameras" << "[" << "{";
  fs << "name" << "c0" << "image_width" << 640 << "image_height" << 480;
  fs << "camera_matrix" << (cv::Mat_<float>(3, 3) << 500, 0, 320, 0, 500, 240, 0, 0, 1);
  fs << "distortion_coefficients" << (cv::Mat_<double>(5, 1) << -0.1, 0.01, 0, 0, 0);
  fs << "cam_from_world_rotation" << cv::Mat(cv::Mat::eye(3, 3, CV_64F));
  fs << "cam_from_world_translation" << (cv::Mat_<double>(1, 3) << 0.5, 0, 2);
  fs << "}" << "]";
  auto rig = ReadRigFromString(fs.releaseAndGetString(), "opencv.yaml");
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  ASSERT_EQ(rig->cameras.size(), 1u);
  EXPECT_EQ(rig->cameras[0].intrinsics.fx, 500);
  EXPECT_EQ(rig->cameras[0].intrinsics.k1, -0.1);
  EXPECT_EQ(rig->cameras[0].cam_from_world.translation.x(), 0.5);
  EXPECT_FALSE(rig->volume.has_value());
}

// A one-camera rig file as text; `fields` overrides a field's YAML text, "" drops it.
std::string CameraYaml(const std::map<std::string, std::string>& fields = {}) {
  std::map<std::string, std::string> f = {
      {"name", "cam0"},
      {"image_width", "720"},
      {"image_height", "576"},
      {"camera_matrix",
       "!!opencv-matrix\n      rows: 3\n      cols: 3\n      dt: d\n      data: [ 800., 0., 360., 0., 800., 288., 0., 0., 1. ]"},
      {"distortion_coefficients",
       "!!opencv-matrix\n      rows: 1\n      cols: 5\n      dt: d\n      data: [ -0.2, 0.05, 0.001, 0.001, 0. ]"},
      {"cam_from_world_rotation",
       "!!opencv-matrix\n      rows: 3\n      cols: 3\n      dt: d\n      data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]"},
      {"cam_from_world_translation",
       "!!opencv-matrix\n      rows: 3\n      cols: 1\n      dt: d\n      data: [ 0., 0., 3. ]"},
  };
  for (const auto& [key, value] : fields) f[key] = value;
  std::string out = "%YAML:1.0\n---\ncameras:\n  -\n";
  const char* order[] = {"name", "image_width", "image_height", "camera_matrix",
                         "distortion_coefficients", "cam_from_world_rotation",
                         "cam_from_world_translation"};
  for (const char* key : order) {
    if (!f[key].empty()) out += std::string("    ") + key + ": " + f[key] + "\n";
  }
  return out;
}

std::string Matrix(int rows, int cols, const std::string& data) {
  return "!!opencv-matrix\n      rows: " + std::to_string(rows) + "\n      cols: " +
         std::to_string(cols) + "\n      dt: d\n      data: [ " + data + " ]";
}

// Reading `text` fails and the message names the file, the camera and the field.
void ExpectRejected(const std::string& text, const std::string& field, const std::string& detail,
                    const std::string& camera = "camera 'cam0'") {
  SCOPED_TRACE(text);
  auto rig = ReadRigFromString(text, "pool/rig.yaml");
  ASSERT_FALSE(rig.ok());
  const std::string& message = rig.error().message;
  EXPECT_EQ(rig.error().code, ErrorCode::kInvalidArgument);
  EXPECT_THAT(message, HasSubstr("pool/rig.yaml"));
  if (!camera.empty()) {
    EXPECT_THAT(message, HasSubstr(camera));
  }
  if (!field.empty()) {
    EXPECT_THAT(message, HasSubstr("field '" + field + "'"));
  }
  EXPECT_THAT(message, HasSubstr(detail));
}

TEST(RigFile, TheTemplateIsValid) {
  auto rig = ReadRigFromString(CameraYaml(), "pool/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  EXPECT_EQ(rig->cameras[0].intrinsics.k1, -0.2);
  EXPECT_EQ(rig->cameras[0].intrinsics.p1, 0.001);
}

TEST(RigFile, RejectsMissingFields) {
  for (const char* field : {"image_width", "image_height", "camera_matrix", "distortion_coefficients",
                            "cam_from_world_rotation", "cam_from_world_translation"}) {
    ExpectRejected(CameraYaml({{field, ""}}), field, "missing");
  }
  ExpectRejected(CameraYaml({{"name", ""}}), "name", "missing", "camera #0");
  ExpectRejected("%YAML:1.0\n---\nvolume: { min: [0, 0, 0], max: [1, 1, 1] }\n", "cameras", "missing", "");
  ExpectRejected("%YAML:1.0\n---\ncameras: []\n", "cameras", "at least one camera", "");
}

TEST(RigFile, RejectsWrongTypes) {
  ExpectRejected(CameraYaml({{"image_width", "wide"}}), "image_width", "expected an integer, got a string");
  ExpectRejected(CameraYaml({{"image_height", "576.5"}}), "image_height", "got a real number");
  ExpectRejected(CameraYaml({{"name", "[a, b]"}}), "name", "expected a string", "camera #0");
  ExpectRejected(CameraYaml({{"camera_matrix", "800"}}), "camera_matrix", "expected a 3x3 !!opencv-matrix, got an integer");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(2, 2, "1, 0, 0, 1")}}), "camera_matrix", "got 2x2");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "1, 0, 0, 1")}}), "camera_matrix", "data has 4 values");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "800, 0, 360, 0, x, 288, 0, 0, 1")}}),
                 "camera_matrix.data[4]", "expected a number");
  ExpectRejected(CameraYaml({{"distortion_coefficients", Matrix(1, 4, "0, 0, 0, 0")}}),
                 "distortion_coefficients", "expected a 1x5 !!opencv-matrix, got 1x4");
  ExpectRejected(CameraYaml({{"cam_from_world_translation", Matrix(3, 3, "0,0,0,0,0,0,0,0,0")}}),
                 "cam_from_world_translation", "got 3x3");
  ExpectRejected("%YAML:1.0\n---\ncameras: 3\n", "cameras", "expected a sequence", "");
  ExpectRejected("%YAML:1.0\n---\ncameras: [ 3 ]\n", "", "expected a map", "camera #0");
}

TEST(RigFile, RejectsOutOfRangeValues) {
  ExpectRejected(CameraYaml({{"image_width", "0"}}), "image_width", "must be in [1, 65535]");
  // Read as a string, but OpenCV's writer would take it for the end of a map (fuzz_rig).
  ExpectRejected(CameraYaml({{"name", "}w1"}}), "name", "must not start with '{', '}', '[' or ']'", "camera #0");
  ExpectRejected(CameraYaml({{"image_height", "-576"}}), "image_height", "got -576");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "0, 0, 360, 0, 800, 288, 0, 0, 1")}}),
                 "camera_matrix", "focal lengths must be positive");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "800, 0, 360, 0, -800, 288, 0, 0, 1")}}),
                 "camera_matrix", "fy=-800");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "800, 0.5, 360, 0, 800, 288, 0, 0, 1")}}),
                 "camera_matrix", "skew must be 0");
  ExpectRejected(CameraYaml({{"camera_matrix", Matrix(3, 3, "800, 0, 360, 0, 800, 288, 0, 0, 2")}}),
                 "camera_matrix", "[fx 0 cx; 0 fy cy; 0 0 1]");
  ExpectRejected(CameraYaml({{"cam_from_world_rotation", Matrix(3, 3, "1.01, 0, 0, 0, 1, 0, 0, 0, 1")}}),
                 "cam_from_world_rotation", "not a rotation");
  ExpectRejected(CameraYaml({{"cam_from_world_rotation", Matrix(3, 3, "-1, 0, 0, 0, 1, 0, 0, 0, 1")}}),
                 "cam_from_world_rotation", "reflection");
  ExpectRejected(CameraYaml({{"cam_from_world_translation", Matrix(3, 1, "0, .Nan, 3")}}),
                 "cam_from_world_translation.data[1]", "must be finite");
  ExpectRejected(CameraYaml({{"distortion_coefficients", Matrix(1, 5, ".Inf, 0, 0, 0, 0")}}),
                 "distortion_coefficients.data[0]", "must be finite");
  ExpectRejected(CameraYaml() + "volume:\n  min: [ 0, 0, 0 ]\n  max: [ 1, -1, 1 ]\n", "volume",
                 "min must be below max", "");
  ExpectRejected(CameraYaml() + "volume:\n  min: [ 0, 0 ]\n  max: [ 1, 1, 1 ]\n", "volume.min",
                 "got 2 values", "");
  ExpectRejected(CameraYaml() + "rig_format_version: 2\n", "rig_format_version", "file says 2", "");
}

TEST(RigFile, SnapsNearlyOrthonormalRotations) {
  // Nine significant digits, as a spreadsheet or another tool might export.
  auto rig = ReadRigFromString(
      CameraYaml({{"cam_from_world_rotation",
                   Matrix(3, 3, "0.707106781, -0.707106781, 0, 0.707106781, 0.707106781, 0, 0, 0, 1")}}),
      "pool/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  const Eigen::Matrix3d& r = rig->cameras[0].cam_from_world.rotation;
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(r(0, 0), std::sqrt(0.5), 1e-9);
}

TEST(RigFile, RejectsDuplicateCameraNames) {
  const std::string one = CameraYaml();
  const std::string camera = one.substr(one.find("  -\n"));
  auto rig = ReadRigFromString(one + camera, "pool/rig.yaml");
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.error().message, HasSubstr("pool/rig.yaml: camera 'cam0': field 'name': duplicate camera name (camera #0"));

  Rig duplicate;
  duplicate.cameras.resize(2);
  for (CameraModel& c : duplicate.cameras) {
    c.name = "same";
    c.intrinsics = {720, 576, 800, 800, 360, 288};
  }
  EXPECT_THAT(WriteRigFile(duplicate, "/nonexistent/never-written.yaml").error().message,
              HasSubstr("duplicate camera name"));
}

TEST(RigFile, MalformedYamlBecomesAnError) {
  for (const std::string& text : {std::string("%YAML:1.0\n---\ncameras: [ {\n"), std::string("%YAML:1.0\n---\n: : :\n"),
                                 std::string("\x01\x02garbage"), std::string(""),
                                 std::string("<?xml version=\"1.0\"?>\n<opencv_storage><cameras>"),
                                 std::string("{ \"cameras\": [ 1, ")}) {
    auto rig = ReadRigFromString(text, "pool/rig.yaml");
    ASSERT_FALSE(rig.ok()) << text;
    EXPECT_THAT(rig.error().message, HasSubstr("pool/rig.yaml")) << text;
  }
}

TEST(RigFile, SyntaxErrorsNameTheLine) {
  auto rig = ReadRigFromString("%YAML:1.0\n---\ncameras:\n  - name: a\n    image_width 720\n    x: 1\n",
                               "pool/rig.yaml");
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.error().message, HasSubstr("pool/rig.yaml:5: malformed file"));
}

TEST(RigFile, RejectsShapesThatHangOpenCvsParser) {
  // fuzz_rig found this: OpenCV 4.6's YAML parser never returns on it (see rig_file.cpp).
  const std::string hang = "%YAML:1.0\n---   name: uw1\n      name: uw1\n.0\n--ge_-M-7w";
  auto rig = ReadRigFromString(hang, "pool/rig.yaml");
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.error().message, HasSubstr("pool/rig.yaml:2: nothing may follow '---'"));
  const std::pair<std::string, std::string> cases[] = {
      {"%YAML:1.0\n---\n  cameras: []\n.0\n--", "pool/rig.yaml:3: top-level keys must start in column 1"},
      {"%YAML:1.0\n---\n{ cameras: [] }\n.0\n--", "pool/rig.yaml:3: rig files are YAML"},
      {"%YAML:1.0\n---\ncameras: []\n...\n--", "pool/rig.yaml:5: only one YAML document"},
      // An empty document ('---' then '...') followed by a "-" line (found by fuzz_rig).
      {"%YAML:1.\n---\n...\n-", "pool/rig.yaml:4: only one YAML document"},
      // ... or on the line of a '...' after content (found by fuzz_rig).
      {"%YAML:1.0\n---\nrig_format%YAML:1.0\n...-rig_f--\n\n", "pool/rig.yaml:4: nothing may follow '...'"},
      {std::string("%YAML:1.0\n---\ncameras: []\n\0--", 29), "pool/rig.yaml: contains NUL bytes"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage></opencv_storage>\n", "pool/rig.yaml:1: rig files are YAML"},
      {"{ \"cameras\": [] }", "pool/rig.yaml:1: rig files are YAML"},
      // OpenCV skips the '\r' and sees a root "--" (found by fuzz_rig: hung for ever).
      {"%YAML:1.0\n\r--\n  -\n    name: cam0\n", "pool/rig.yaml:2: control character 0x0d"},
      {"%YAML:1.0\ncameras:\n\t- name: cam0\n", "pool/rig.yaml:3: control character 0x09"},
  };
  for (const auto& [text, message] : cases) {
    auto r = ReadRigFromString(text, "pool/rig.yaml");
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_THAT(r.error().message, HasSubstr(message)) << text;
  }
  // Comments and blank lines before the content and CRLF line ends are fine.
  std::string crlf;
  for (const char c : "%YAML:1.0\n# pool rig\n\n" + CameraYaml().substr(10)) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  auto ok = ReadRigFromString(crlf, "pool/rig.yaml");
  EXPECT_TRUE(ok.ok()) << ok.error().ToString();
}

TEST(RigFile, MissingFileIsNotFound) {
  auto rig = ReadRigFile("/nonexistent/rig.yaml");
  ASSERT_FALSE(rig.ok());
  EXPECT_EQ(rig.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(rig.error().message, HasSubstr("/nonexistent/rig.yaml"));
}

TEST(RigFile, WriterRefusesInvalidRigs) {
  Rig rig;
  rig.cameras.resize(1);
  rig.cameras[0].name = "cam";
  rig.cameras[0].intrinsics.width = 720;
  rig.cameras[0].intrinsics.height = 576;  // fx = fy = 0
  TempDir dir;
  const Status status = WriteRigFile(rig, dir.File("rig.yaml"));
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.error().message, HasSubstr("focal lengths must be positive"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("rig.yaml")));
}

}  // namespace
}  // namespace swimcap

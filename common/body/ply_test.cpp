#include "common/body/ply.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "common/body/humanoid.h"
#include "common/body/motion.h"

namespace swimcap::body {
namespace {

Mesh CrawlMesh() {
  const FrontCrawlMotion swim;
  return BodyMesh(swim.model(), swim.PoseAt(Milliseconds(300)), {.slices = 12, .rings = 3});
}

void ExpectSameMesh(const Mesh& a, const Mesh& b, double tolerance) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  ASSERT_EQ(a.normals.size(), b.normals.size());
  ASSERT_EQ(a.segments, b.segments);
  for (std::size_t i = 0; i < a.vertices.size(); ++i) {
    ASSERT_LT((a.vertices[i] - b.vertices[i]).norm(), tolerance) << i;
    if (!a.normals.empty()) {
      ASSERT_LT((a.normals[i] - b.normals[i]).norm(), 1e-6) << i;
    }
  }
  for (std::size_t i = 0; i < a.triangles.size(); ++i)
    ASSERT_EQ(a.triangles[i], b.triangles[i]) << i;
}

std::string Message(std::string_view data) {
  auto mesh = ParsePly(data, "test.ply");
  return mesh.ok() ? std::string("ok") : mesh.error().message;
}

TEST(Ply, BinaryAndAsciiRoundTrip) {
  const Mesh mesh = CrawlMesh();
  ASSERT_TRUE(mesh.Check().ok());
  for (PlyEncoding encoding : {PlyEncoding::kBinaryLittleEndian, PlyEncoding::kAscii}) {
    auto back = ParsePly(EncodePly(mesh, encoding));
    ASSERT_TRUE(back.ok()) << back.error().message;
    ExpectSameMesh(mesh, *back, 1e-6);  // float32 in the file: ~1e-7 m at 2 m
  }
  // Binary size is exactly header + 28 bytes per vertex (6 floats + int) + 13 per face.
  const std::string bytes = EncodePly(mesh);
  const std::size_t header = bytes.find("end_header\n") + 11;
  EXPECT_EQ(bytes.size() - header, mesh.vertices.size() * 28 + mesh.triangles.size() * 13);
}

TEST(Ply, IndependentPythonReaderAgrees) {
  const char* source = std::getenv("SWIMCAP_SOURCE_DIR");
  if (source == nullptr || std::system("python3 -c 'import json, struct' >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "SKIP: needs python3 and SWIMCAP_SOURCE_DIR (run through ctest)";
  }
  const Mesh mesh = CrawlMesh();
  const auto dir =
      std::filesystem::temp_directory_path() / ("swimcap_ply_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (PlyEncoding encoding : {PlyEncoding::kBinaryLittleEndian, PlyEncoding::kAscii}) {
    const std::string path = (dir / "mesh.ply").string();
    ASSERT_TRUE(WritePlyFile(mesh, path, encoding).ok());
    const std::string command =
        std::string("python3 ") + source + "/common/body/ply_check.py " + path;
    FILE* pipe = popen(command.c_str(), "r");
    ASSERT_NE(pipe, nullptr);
    std::string output;
    char buffer[4096];
    while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
    ASSERT_EQ(pclose(pipe), 0) << output;
    const auto summary = nlohmann::json::parse(output);
    EXPECT_EQ(summary["vertices"].get<std::size_t>(), mesh.vertices.size());
    EXPECT_EQ(summary["faces"].get<std::size_t>(), mesh.triangles.size());
    EXPECT_EQ(summary["corners"].get<std::size_t>(), 3 * mesh.triangles.size());
    EXPECT_TRUE(summary["has_normals"].get<bool>());
    // Per-label vertex counts match the mesh, and every one of the 15 segments is there.
    std::map<int, std::size_t> labels;
    for (int label : mesh.segments) ++labels[label];
    ASSERT_EQ(summary["labels"].size(), static_cast<std::size_t>(kHumanoidSegmentCount));
    for (const auto& [label, count] : labels) {
      EXPECT_EQ(summary["labels"][std::to_string(label)].get<std::size_t>(), count) << label;
    }
    Eigen::Vector3d lo = mesh.vertices[0], hi = mesh.vertices[0], mean = Eigen::Vector3d::Zero();
    for (const auto& v : mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
      mean += v / static_cast<double>(mesh.vertices.size());
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(summary["min"][k].get<double>(), lo[k], 1e-5);
      EXPECT_NEAR(summary["max"][k].get<double>(), hi[k], 1e-5);
      EXPECT_NEAR(summary["mean"][k].get<double>(), mean[k], 1e-5);
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(Ply, ReadsForeignLayoutsAndPolygons) {
  // Other writers: double coordinates, uchar labels named "label", extra properties and
  // elements, a quad (fan-triangulated), CRLF line ends, comments.
  const std::string ascii =
      "ply\r\nformat ascii 1.0\r\ncomment from elsewhere\r\nelement vertex 4\r\n"
      "property double x\r\nproperty double y\r\nproperty double z\r\nproperty uchar red\r\n"
      "property uchar label\r\nelement face 1\r\nproperty list uchar uint vertex_index\r\n"
      "property float quality\r\nelement edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
      "end_header\r\n0 0 0 255 3\r\n1 0 0 0 3\r\n1 1 0 0 4\r\n0 1 0 9 4\r\n4 0 1 2 3 0.5\r\n0 "
      "2\r\n";
  auto mesh = ParsePly(ascii, "foreign.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.error().message;
  EXPECT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->segments, (std::vector<int>{3, 3, 4, 4}));
  ASSERT_EQ(mesh->triangles.size(), 2u);
  EXPECT_EQ(mesh->triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_TRUE(mesh->normals.empty());

  // Big-endian binary with a short count type.
  std::string big =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list ushort int vertex_indices\nend_header\n";
  auto put_be = [&](const void* p, int n) {
    for (int i = n - 1; i >= 0; --i) big += static_cast<const char*>(p)[i];
  };
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 2.f, 0.f}) put_be(&v, 4);
  const std::uint16_t three = 3;
  put_be(&three, 2);
  for (std::int32_t i : {0, 1, 2}) put_be(&i, 4);
  auto be = ParsePly(big, "big.ply");
  ASSERT_TRUE(be.ok()) << be.error().message;
  EXPECT_EQ(be->vertices[2], Eigen::Vector3d(0, 2, 0));
  EXPECT_EQ(be->triangles[0], Eigen::Vector3i(0, 1, 2));
}

TEST(Ply, BadHeadersNameTheLine) {
  EXPECT_NE(Message("PLY\n").find("not a PLY file"), std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 2.0\nend_header\n")
                .find("header line 2: unsupported PLY version '2.0'"),
            std::string::npos);
  EXPECT_NE(Message("ply\nformat binary 1.0\n").find("header line 2: unknown format 'binary'"),
            std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 1.0\nelement vertex -3\nend_header\n")
                .find("header line 3: element 'vertex' count '-3'"),
            std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n")
                .find("header line 4: unknown property type 'float128'"),
            std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float "
                    "y\nend_header\n")
                .find("header line 3: element 'vertex' needs a scalar property 'z'"),
            std::string::npos);
  EXPECT_NE(
      Message("ply\nformat ascii 1.0\nelement vertex 0\n").find("file ends before 'end_header'"),
      std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 1.0\nbanana\nend_header\n")
                .find("header line 3: unknown keyword 'banana'"),
            std::string::npos);
  EXPECT_NE(Message("ply\nproperty float x\n").find("header line 2"), std::string::npos);
  EXPECT_NE(Message("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float "
                    "y\nproperty float z\nproperty float segment\nend_header\n0 0 0 1\n")
                .find("'segment' must be a scalar integer"),
            std::string::npos);
  EXPECT_NE(
      Message("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float "
              "y\nproperty float z\nelement face 0\nproperty int vertex_indices\nend_header\n")
          .find("header line 7: element 'face' needs an integer list"),
      std::string::npos);
}

TEST(Ply, BadDataNamesTheElementAndItem) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  EXPECT_EQ(Message(head + "0 0 0\n1 0 0\n3 0 1 1\n"), "ok");
  EXPECT_NE(Message(head + "0 0 0\n1 0 abc\n3 0 1 1\n")
                .find("vertex 1 of 2: property 'z': 'abc' is not a number"),
            std::string::npos);
  EXPECT_NE(
      Message(head + "0 0 0\n1 0\n3 0 1 1\n").find("vertex 1 of 2: property 'z': too few values"),
      std::string::npos);
  EXPECT_NE(
      Message(head + "0 0 0 7\n1 0 0\n3 0 1 1\n").find("vertex 0 of 2: unexpected extra value '7'"),
      std::string::npos);
  EXPECT_NE(Message(head + "0 0 0\n1 0 0\n3 0 1 2\n")
                .find("face 0 of 1: vertex index 2 out of range (2 vertices)"),
            std::string::npos);
  EXPECT_NE(Message(head + "0 0 0\n1 0 0\n2 0 1\n").find("face 0 of 1: polygon has 2 vertices"),
            std::string::npos);
  EXPECT_NE(Message(head + "0 0 0\n1 0 0\n3 0 1.5 1\n").find("'1.5' is not an integer"),
            std::string::npos);
  EXPECT_NE(Message(head + "0 0 0\n1 0 nan\n3 0 1 1\n").find("not finite"), std::string::npos);
  EXPECT_NE(Message(head + "0 0 0\n").find("truncated data"), std::string::npos);

  // Binary: truncation inside an item, and counts the file cannot hold.
  const std::string bin = EncodePly(CrawlMesh());
  const std::string message = Message(bin.substr(0, bin.size() - 5));
  EXPECT_NE(message.find("face"), std::string::npos) << message;
  EXPECT_NE(message.find("truncated data"), std::string::npos) << message;
  EXPECT_NE(
      Message("ply\nformat binary_little_endian 1.0\nelement vertex 300000000\nproperty float x\n"
              "property float y\nproperty float z\nend_header\n\x01\x02")
          .find("declares 300000000 items"),
      std::string::npos);
}

TEST(Ply, FileErrorsNameThePath) {
  auto missing = ReadPlyFile("/nonexistent/dir/mesh.ply");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/dir/mesh.ply"), std::string::npos);
  Mesh bad;
  bad.vertices.push_back(Eigen::Vector3d::Zero());
  bad.triangles.push_back({0, 0, 1});
  EXPECT_FALSE(WritePlyFile(bad, "/tmp/never_written.ply").ok());
}

}  // namespace
}  // namespace swimcap::body

// PLY meshes (Turk's polygon file format) with an optional per-vertex segment label.
//
// Written: binary little-endian (default) or ASCII, vertex properties float x y z,
// float nx ny nz (if the mesh has normals), int segment (if it has labels), and faces as
// `property list uchar int vertex_indices`. See docs/body-model.md "Mesh files".
//
// Read: ASCII, binary_little_endian and binary_big_endian; any scalar property types
// (char/int8 ... double/float64); vertex x y z required, nx ny nz and an integer
// `segment` (or `label`) optional; faces from `vertex_indices` (or `vertex_index`), fan-
// triangulated; other elements and properties skipped. Bad input gives an Error naming
// the file, and the header line or the element and item where it went wrong.
#pragma once

#include <string>
#include <string_view>

#include "common/body/mesh.h"
#include "common/result.h"

namespace swimcap::body {

enum class PlyEncoding { kBinaryLittleEndian, kAscii };

std::string EncodePly(const Mesh& mesh, PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian);
/// Parses a whole PLY file held in memory; `name` is used in error messages.
Result<Mesh> ParsePly(std::string_view data, const std::string& name = "<memory>");

Status WritePlyFile(const Mesh& mesh, const std::string& path,
                    PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian);
Result<Mesh> ReadPlyFile(const std::string& path);

}  // namespace swimcap::body

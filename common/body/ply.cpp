#include "common/body/ply.h"

#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <vector>

#include <fmt/format.h>

namespace swimcap::body {

namespace {

// ---------------------------------------------------------------------------------------
// Writing

template <typename T>
void PutLittleEndian(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  }
  out.append(bytes, sizeof(T));
}

// ---------------------------------------------------------------------------------------
// Reading

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<Type> ParseType(std::string_view name) {
  if (name == "char" || name == "int8") return Type::kInt8;
  if (name == "uchar" || name == "uint8") return Type::kUint8;
  if (name == "short" || name == "int16") return Type::kInt16;
  if (name == "ushort" || name == "uint16") return Type::kUint16;
  if (name == "int" || name == "int32") return Type::kInt32;
  if (name == "uint" || name == "uint32") return Type::kUint32;
  if (name == "float" || name == "float32") return Type::kFloat32;
  if (name == "double" || name == "float64") return Type::kFloat64;
  return std::nullopt;
}

std::size_t TypeSize(Type type) {
  switch (type) {
    case Type::kInt8:
    case Type::kUint8:
      return 1;
    case Type::kInt16:
    case Type::kUint16:
      return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 1;
}

bool IsInteger(Type type) {
  return type != Type::kFloat32 && type != Type::kFloat64;
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUint8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
  int header_line = 0;
};

enum class Format { kAscii, kBinaryLittle, kBinaryBig };

class Reader {
 public:
  Reader(std::string_view data, Format format, std::size_t offset)
      : data_(data), format_(format), pos_(offset) {}

  // Reads one scalar; on failure sets error_ (caller formats the context).
  bool Scalar(Type type, double& value) {
    if (format_ == Format::kAscii) return AsciiScalar(type, value);
    const std::size_t size = TypeSize(type);
    if (data_.size() - pos_ < size) {
      error_ =
          fmt::format("truncated data: needs {} more bytes at byte offset {}, file has {} bytes",
                      size, pos_, data_.size());
      return false;
    }
    unsigned char bytes[8];
    std::memcpy(bytes, data_.data() + pos_, size);
    pos_ += size;
    const bool swap = (format_ == Format::kBinaryBig) != (std::endian::native == std::endian::big);
    if (swap) {
      for (std::size_t i = 0; i < size / 2; ++i) std::swap(bytes[i], bytes[size - 1 - i]);
    }
    switch (type) {
      case Type::kInt8: {
        std::int8_t v;
        std::memcpy(&v, bytes, 1);
        value = v;
        break;
      }
      case Type::kUint8: {
        std::uint8_t v;
        std::memcpy(&v, bytes, 1);
        value = v;
        break;
      }
      case Type::kInt16: {
        std::int16_t v;
        std::memcpy(&v, bytes, 2);
        value = v;
        break;
      }
      case Type::kUint16: {
        std::uint16_t v;
        std::memcpy(&v, bytes, 2);
        value = v;
        break;
      }
      case Type::kInt32: {
        std::int32_t v;
        std::memcpy(&v, bytes, 4);
        value = v;
        break;
      }
      case Type::kUint32: {
        std::uint32_t v;
        std::memcpy(&v, bytes, 4);
        value = v;
        break;
      }
      case Type::kFloat32: {
        float v;
        std::memcpy(&v, bytes, 4);
        value = v;
        break;
      }
      case Type::kFloat64: {
        double v;
        std::memcpy(&v, bytes, 8);
        value = v;
        break;
      }
    }
    return true;
  }

  std::size_t remaining() const { return data_.size() - pos_; }
  std::size_t position() const { return pos_; }
  const std::string& error() const { return error_; }
  bool ascii() const { return format_ == Format::kAscii; }

  /// ASCII: the rest of the current line must be empty (one element per line).
  bool EndOfAsciiLine() {
    while (pos_ < data_.size() &&
           (data_[pos_] == ' ' || data_[pos_] == '\t' || data_[pos_] == '\r'))
      ++pos_;
    if (pos_ < data_.size() && data_[pos_] != '\n') {
      error_ = fmt::format("unexpected extra value '{}' at the end of the line", Token(pos_));
      return false;
    }
    if (pos_ < data_.size()) ++pos_;
    return true;
  }

 private:
  std::string Token(std::size_t at) const {
    std::size_t end = at;
    while (end < data_.size() && end - at < 32 &&
           !std::isspace(static_cast<unsigned char>(data_[end])))
      ++end;
    return std::string(data_.substr(at, end - at));
  }

  bool AsciiScalar(Type type, double& value) {
    // Values of one element are on one line; blank lines between elements are allowed.
    while (pos_ < data_.size() &&
           (data_[pos_] == ' ' || data_[pos_] == '\t' || data_[pos_] == '\r' ||
            (data_[pos_] == '\n' && at_line_start_))) {
      ++pos_;
    }
    if (pos_ >= data_.size() || data_[pos_] == '\n') {
      error_ = pos_ >= data_.size() ? std::string("truncated data: file ends early")
                                    : std::string("too few values on the line");
      return false;
    }
    at_line_start_ = false;
    const char* begin = data_.data() + pos_;
    const char* end = data_.data() + data_.size();
    const char* token_end = begin;
    while (token_end < end && !std::isspace(static_cast<unsigned char>(*token_end))) ++token_end;
    double v = 0;
    auto [ptr, ec] = std::from_chars(begin, token_end, v);
    if (ec != std::errc() || ptr != token_end) {
      error_ = fmt::format("'{}' is not a number", Token(pos_));
      return false;
    }
    if (IsInteger(type) && (v != std::floor(v) || !std::isfinite(v))) {
      error_ = fmt::format("'{}' is not an integer", Token(pos_));
      return false;
    }
    pos_ += static_cast<std::size_t>(token_end - begin);
    value = v;
    return true;
  }

 public:
  void StartAsciiLine() { at_line_start_ = true; }

 private:
  std::string_view data_;
  Format format_;
  std::size_t pos_;
  std::string error_;
  bool at_line_start_ = true;
};

Error HeaderError(const std::string& name, int line, const std::string& what) {
  return MakeError(ErrorCode::kInvalidArgument, "{}: PLY header line {}: {}", name, line, what);
}

std::vector<std::string_view> Split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

int FindProperty(const Element& element, std::string_view name) {
  for (std::size_t i = 0; i < element.properties.size(); ++i) {
    if (element.properties[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

std::string EncodePly(const Mesh& mesh, PlyEncoding encoding) {
  const bool normals = !mesh.normals.empty() && mesh.normals.size() == mesh.vertices.size();
  const bool labels = !mesh.segments.empty() && mesh.segments.size() == mesh.vertices.size();
  const bool ascii = encoding == PlyEncoding::kAscii;
  std::string out = fmt::format(
      "ply\nformat {} 1.0\ncomment swimcap body mesh: metres; segment = body segment index, -1 = "
      "none\n"
      "element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
      ascii ? "ascii" : "binary_little_endian", mesh.vertices.size());
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (labels) out += "property int segment\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n",
                     mesh.triangles.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f p = mesh.vertices[i].cast<float>();
    if (ascii) {
      out += fmt::format("{} {} {}", p.x(), p.y(), p.z());
      if (normals) {
        const Eigen::Vector3f n = mesh.normals[i].cast<float>();
        out += fmt::format(" {} {} {}", n.x(), n.y(), n.z());
      }
      if (labels) out += fmt::format(" {}", mesh.segments[i]);
      out += '\n';
    } else {
      for (int k = 0; k < 3; ++k) PutLittleEndian(out, p[k]);
      if (normals) {
        const Eigen::Vector3f n = mesh.normals[i].cast<float>();
        for (int k = 0; k < 3; ++k) PutLittleEndian(out, n[k]);
      }
      if (labels) PutLittleEndian(out, static_cast<std::int32_t>(mesh.segments[i]));
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (ascii) {
      out += fmt::format("3 {} {} {}\n", t[0], t[1], t[2]);
    } else {
      PutLittleEndian(out, std::uint8_t{3});
      for (int k = 0; k < 3; ++k) PutLittleEndian(out, static_cast<std::int32_t>(t[k]));
    }
  }
  return out;
}

Result<Mesh> ParsePly(std::string_view data, const std::string& name) {
  // --- header
  std::size_t pos = 0;
  int line_number = 0;
  auto next_line = [&](std::string_view& line) {
    if (pos >= data.size()) return false;
    std::size_t end = data.find('\n', pos);
    if (end == std::string_view::npos) end = data.size();
    line = data.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = end + (end < data.size() ? 1 : 0);
    ++line_number;
    return true;
  };
  std::string_view line;
  if (!next_line(line) || line != "ply") {
    return MakeError(ErrorCode::kInvalidArgument, "{}: not a PLY file (first line must be 'ply')",
                     name);
  }
  std::optional<Format> format;
  std::vector<Element> elements;
  bool ended = false;
  while (!ended) {
    if (!next_line(line))
      return HeaderError(name, line_number + 1, "file ends before 'end_header'");
    if (line.size() > 4096)
      return HeaderError(name, line_number, "line longer than 4096 characters");
    const std::vector<std::string_view> words = Split(line);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      if (format) return HeaderError(name, line_number, "second 'format' line");
      if (words.size() != 3)
        return HeaderError(name, line_number, "expected 'format <encoding> 1.0'");
      if (words[2] != "1.0") {
        return HeaderError(name, line_number,
                           fmt::format("unsupported PLY version '{}'", words[2]));
      }
      if (words[1] == "ascii")
        format = Format::kAscii;
      else if (words[1] == "binary_little_endian")
        format = Format::kBinaryLittle;
      else if (words[1] == "binary_big_endian")
        format = Format::kBinaryBig;
      else
        return HeaderError(name, line_number, fmt::format("unknown format '{}'", words[1]));
    } else if (key == "element") {
      if (!format) return HeaderError(name, line_number, "'element' before 'format'");
      if (words.size() != 3)
        return HeaderError(name, line_number, "expected 'element <name> <count>'");
      std::uint64_t count = 0;
      auto [ptr, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), count);
      if (ec != std::errc() || ptr != words[2].data() + words[2].size()) {
        return HeaderError(name, line_number,
                           fmt::format("element '{}' count '{}' is not a non-negative integer",
                                       words[1], words[2]));
      }
      for (const Element& e : elements) {
        if (e.name == words[1])
          return HeaderError(name, line_number,
                             fmt::format("element '{}' defined twice", words[1]));
      }
      elements.push_back(Element{std::string(words[1]), count, {}, line_number});
    } else if (key == "property") {
      if (elements.empty())
        return HeaderError(name, line_number, "'property' before any 'element'");
      Property property;
      if (words.size() == 5 && words[1] == "list") {
        auto count_type = ParseType(words[2]);
        auto item_type = ParseType(words[3]);
        if (!count_type || !item_type) {
          return HeaderError(name, line_number,
                             fmt::format("unknown type in 'list {} {}'", words[2], words[3]));
        }
        if (!IsInteger(*count_type)) {
          return HeaderError(name, line_number,
                             fmt::format("list count type '{}' must be an integer type", words[2]));
        }
        property = Property{std::string(words[4]), *item_type, true, *count_type};
      } else if (words.size() == 3 && words[1] != "list") {
        auto type = ParseType(words[1]);
        if (!type)
          return HeaderError(name, line_number,
                             fmt::format("unknown property type '{}'", words[1]));
        property = Property{std::string(words[2]), *type, false, Type::kUint8};
      } else {
        return HeaderError(
            name, line_number,
            "expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      if (FindProperty(elements.back(), property.name) >= 0) {
        return HeaderError(name, line_number,
                           fmt::format("property '{}' defined twice", property.name));
      }
      elements.back().properties.push_back(property);
    } else if (key == "end_header") {
      ended = true;
    } else {
      return HeaderError(name, line_number, fmt::format("unknown keyword '{}'", key));
    }
  }
  if (!format) return HeaderError(name, line_number, "no 'format' line before 'end_header'");

  // --- what we need from the elements
  const Element* vertex_element = nullptr;
  const Element* face_element = nullptr;
  for (const Element& e : elements) {
    if (e.name == "vertex") vertex_element = &e;
    if (e.name == "face") face_element = &e;
  }
  if (vertex_element == nullptr) return HeaderError(name, line_number, "no 'vertex' element");
  int xyz[3], nxyz[3] = {-1, -1, -1};
  const char* axes[] = {"x", "y", "z"};
  const char* normal_axes[] = {"nx", "ny", "nz"};
  for (int k = 0; k < 3; ++k) {
    xyz[k] = FindProperty(*vertex_element, axes[k]);
    if (xyz[k] < 0 || vertex_element->properties[xyz[k]].is_list) {
      return HeaderError(name, vertex_element->header_line,
                         fmt::format("element 'vertex' needs a scalar property '{}'", axes[k]));
    }
    nxyz[k] = FindProperty(*vertex_element, normal_axes[k]);
  }
  const bool has_normals = nxyz[0] >= 0 && nxyz[1] >= 0 && nxyz[2] >= 0 &&
                           !vertex_element->properties[nxyz[0]].is_list &&
                           !vertex_element->properties[nxyz[1]].is_list &&
                           !vertex_element->properties[nxyz[2]].is_list;
  int label = FindProperty(*vertex_element, "segment");
  if (label < 0) label = FindProperty(*vertex_element, "label");
  if (label >= 0) {
    const Property& p = vertex_element->properties[label];
    if (p.is_list || !IsInteger(p.type)) {
      return HeaderError(name, vertex_element->header_line,
                         fmt::format("vertex property '{}' must be a scalar integer", p.name));
    }
  }
  int indices = -1;
  if (face_element != nullptr) {
    indices = FindProperty(*face_element, "vertex_indices");
    if (indices < 0) indices = FindProperty(*face_element, "vertex_index");
    if (indices < 0 || !face_element->properties[indices].is_list ||
        !IsInteger(face_element->properties[indices].type)) {
      return HeaderError(name, face_element->header_line,
                         "element 'face' needs an integer list property 'vertex_indices'");
    }
  }

  // --- data
  if (vertex_element->count > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: too many vertices ({})", name,
                     vertex_element->count);
  }
  Reader reader(data, *format, pos);
  Mesh mesh;
  std::vector<double> values;
  for (const Element& element : elements) {
    // Each item needs at least this many bytes (binary) or characters (ASCII), so counts
    // larger than the file can hold are rejected before anything is allocated.
    if (element.properties.empty()) continue;  // items without properties hold no data
    std::size_t min_item = 0;
    for (const Property& p : element.properties) {
      min_item += reader.ascii() ? 2 : TypeSize(p.is_list ? p.count_type : p.type);
    }
    // (ASCII: the last line may lack its newline, hence the + 1.)
    const std::size_t available = reader.remaining() + (reader.ascii() ? 1 : 0);
    if (element.count > available / min_item) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}: truncated data: element '{}' declares {} items, which need at least {} "
                       "bytes, but only {} bytes follow (header line {})",
                       name, element.name, element.count, element.count * min_item,
                       reader.remaining(), element.header_line);
    }
    const bool is_vertex = &element == vertex_element;
    const bool is_face = &element == face_element;
    if (is_vertex) {
      mesh.vertices.reserve(element.count);
      if (has_normals) mesh.normals.reserve(element.count);
      if (label >= 0) mesh.segments.reserve(element.count);
    }
    if (is_face) mesh.triangles.reserve(element.count);
    values.resize(element.properties.size());
    std::vector<std::int64_t> polygon;
    for (std::uint64_t item = 0; item < element.count; ++item) {
      auto fail = [&](const std::string& what) {
        return MakeError(ErrorCode::kInvalidArgument, "{}: {} {} of {}: {}", name, element.name,
                         item, element.count, what);
      };
      if (reader.ascii()) reader.StartAsciiLine();
      for (std::size_t k = 0; k < element.properties.size(); ++k) {
        const Property& p = element.properties[k];
        if (!p.is_list) {
          if (!reader.Scalar(p.type, values[k]))
            return fail(fmt::format("property '{}': {}", p.name, reader.error()));
          continue;
        }
        double count = 0;
        if (!reader.Scalar(p.count_type, count))
          return fail(fmt::format("list '{}' count: {}", p.name, reader.error()));
        if (count < 0) return fail(fmt::format("list '{}' has negative count {}", p.name, count));
        const bool keep = is_face && static_cast<int>(k) == indices;
        if (keep) {
          if (count < 3)
            return fail(fmt::format("polygon has {} vertices (need at least 3)", count));
          polygon.clear();
        }
        for (double j = 0; j < count; ++j) {
          double v = 0;
          if (!reader.Scalar(p.type, v))
            return fail(fmt::format("list '{}' item {}: {}", p.name, j, reader.error()));
          if (keep) {
            if (v < 0 || v >= static_cast<double>(vertex_element->count)) {
              return fail(fmt::format("vertex index {} out of range ({} vertices)", v,
                                      vertex_element->count));
            }
            polygon.push_back(static_cast<std::int64_t>(v));
          }
        }
        if (keep) {
          for (std::size_t j = 1; j + 1 < polygon.size(); ++j) {
            mesh.triangles.emplace_back(static_cast<int>(polygon[0]), static_cast<int>(polygon[j]),
                                        static_cast<int>(polygon[j + 1]));
          }
        }
      }
      if (reader.ascii() && !reader.EndOfAsciiLine()) return fail(reader.error());
      if (is_vertex) {
        const Eigen::Vector3d p(values[xyz[0]], values[xyz[1]], values[xyz[2]]);
        if (!p.allFinite()) return fail("vertex coordinate is not finite");
        mesh.vertices.push_back(p);
        if (has_normals) {
          Eigen::Vector3d n(values[nxyz[0]], values[nxyz[1]], values[nxyz[2]]);
          if (!n.allFinite()) return fail("normal is not finite");
          mesh.normals.push_back(n);
        }
        if (label >= 0) {
          const double l = values[label];
          if (l < std::numeric_limits<int>::min() || l > std::numeric_limits<int>::max()) {
            return fail(fmt::format("segment label {} out of range", l));
          }
          mesh.segments.push_back(static_cast<int>(l));
        }
      }
    }
  }
  return mesh;
}

Status WritePlyFile(const Mesh& mesh, const std::string& path, PlyEncoding encoding) {
  SWIMCAP_RETURN_IF_ERROR(mesh.Check());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return MakeError(ErrorCode::kIo, "{}: cannot open for writing", path);
  const std::string bytes = EncodePly(mesh, encoding);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return MakeError(ErrorCode::kIo, "{}: write failed", path);
  return OkStatus();
}

Result<Mesh> ReadPlyFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open", path);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, "{}: read failed", path);
  return ParsePly(buffer.str(), path);
}

}  // namespace swimcap::body

#include "capture/camera.h"

#include <algorithm>
#include <cctype>
#include <mutex>
#include <utility>

#include <fmt/format.h>

namespace swimcap::capture {

namespace {

struct PixelFormatEntry {
  PixelFormat format;
  const char* name;
};

// Names follow FFmpeg's pix_fmt names where one exists, so logs, configs and ffprobe agree.
constexpr PixelFormatEntry kPixelFormats[] = {
    {PixelFormat::kMono8, "gray"},       {PixelFormat::kRgb24, "rgb24"},
    {PixelFormat::kBgr24, "bgr24"},      {PixelFormat::kYuv420p, "yuv420p"},
    {PixelFormat::kYuyv422, "yuyv422"},  {PixelFormat::kUyvy422, "uyvy422"},
    {PixelFormat::kMjpeg, "mjpeg"},      {PixelFormat::kDv, "dv"},
};

// Accepted spellings besides the canonical name (GenICam / V4L2 fourcc names).
struct Alias {
  const char* alias;
  PixelFormat format;
};
constexpr Alias kPixelFormatAliases[] = {
    {"mono8", PixelFormat::kMono8}, {"grey", PixelFormat::kMono8},
    {"yuyv", PixelFormat::kYuyv422}, {"uyvy", PixelFormat::kUyvy422},
    {"i420", PixelFormat::kYuv420p}, {"mjpg", PixelFormat::kMjpeg},
};

struct FieldOrderEntry {
  FieldOrder order;
  const char* name;
};
constexpr FieldOrderEntry kFieldOrders[] = {
    {FieldOrder::kProgressive, "progressive"},
    {FieldOrder::kTopFirst, "top-first"},
    {FieldOrder::kBottomFirst, "bottom-first"},
    {FieldOrder::kUnknown, "unknown"},
};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

const char* PixelFormatName(PixelFormat format) {
  for (const auto& entry : kPixelFormats) {
    if (entry.format == format) return entry.name;
  }
  return "invalid";
}

Result<PixelFormat> ParsePixelFormat(const std::string& name) {
  const std::string lower = Lower(name);
  for (const auto& entry : kPixelFormats) {
    if (lower == entry.name) return entry.format;
  }
  for (const auto& alias : kPixelFormatAliases) {
    if (lower == alias.alias) return alias.format;
  }
  std::string known;
  for (const auto& entry : kPixelFormats) {
    if (!known.empty()) known += ", ";
    known += entry.name;
  }
  return MakeError(ErrorCode::kInvalidArgument, "unknown pixel format '{}' (known: {})", name,
                   known);
}

const char* FieldOrderName(FieldOrder order) {
  for (const auto& entry : kFieldOrders) {
    if (entry.order == order) return entry.name;
  }
  return "invalid";
}

Result<FieldOrder> ParseFieldOrder(const std::string& name) {
  const std::string lower = Lower(name);
  for (const auto& entry : kFieldOrders) {
    if (lower == entry.name) return entry.order;
  }
  if (lower == "tff") return FieldOrder::kTopFirst;
  if (lower == "bff") return FieldOrder::kBottomFirst;
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown field order '{}' (known: progressive, top-first, bottom-first, "
                   "unknown; also tff, bff)",
                   name);
}

bool IsCompressed(PixelFormat format) {
  return format == PixelFormat::kMjpeg || format == PixelFormat::kDv;
}

std::size_t FrameBytes(const Format& format) {
  if (format.width <= 0 || format.height <= 0) return 0;
  const auto pixels = static_cast<std::size_t>(format.width) * static_cast<std::size_t>(format.height);
  switch (format.pixel_format) {
    case PixelFormat::kMono8: return pixels;
    case PixelFormat::kRgb24:
    case PixelFormat::kBgr24: return pixels * 3;
    case PixelFormat::kYuv420p: {
      // Chroma planes round up for odd sizes, as FFmpeg lays them out.
      const auto cw = static_cast<std::size_t>((format.width + 1) / 2);
      const auto ch = static_cast<std::size_t>((format.height + 1) / 2);
      return pixels + 2 * cw * ch;
    }
    case PixelFormat::kYuyv422:
    case PixelFormat::kUyvy422: return pixels * 2;
    case PixelFormat::kMjpeg:
    case PixelFormat::kDv: return 0;
  }
  return 0;
}

Status Format::Check() const {
  if (width <= 0 || height <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "format size {}x{} must be positive", width,
                     height);
  }
  if (rate_num <= 0 || rate_den <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "frame rate {}/{} must be positive", rate_num,
                     rate_den);
  }
  if ((pixel_format == PixelFormat::kYuyv422 || pixel_format == PixelFormat::kUyvy422) &&
      width % 2 != 0) {
    return MakeError(ErrorCode::kInvalidArgument, "{} needs an even width, got {}",
                     PixelFormatName(pixel_format), width);
  }
  return OkStatus();
}

Duration Format::FramePeriod() const {
  if (rate_num <= 0 || rate_den <= 0) return Duration(0);
  return ::swimcap::FramePeriod(rate_num, rate_den);
}

std::string Format::ToString() const {
  std::string s = fmt::format("{} {}x{} {}/{} fps", PixelFormatName(pixel_format), width, height,
                              rate_num, rate_den);
  if (field_order != FieldOrder::kProgressive) {
    s += " ";
    s += FieldOrderName(field_order);
  }
  return s;
}

namespace {
std::mutex& RegistryMutex() {
  static std::mutex mutex;
  return mutex;
}
}  // namespace

BackendRegistry& BackendRegistry::Instance() {
  static BackendRegistry registry;
  return registry;
}

void BackendRegistry::Register(const std::string& name, Factory factory) {
  std::lock_guard lock(RegistryMutex());
  // First registration wins: a name is a backend's identity in configs and manifests.
  factories_.emplace(name, std::move(factory));
}

std::vector<std::string> BackendRegistry::Names() const {
  std::lock_guard lock(RegistryMutex());
  std::vector<std::string> names;
  names.reserve(factories_.size());
  for (const auto& [name, factory] : factories_) names.push_back(name);
  return names;
}

Result<std::unique_ptr<CameraBackend>> BackendRegistry::Create(const std::string& name) const {
  Factory factory;
  {
    std::lock_guard lock(RegistryMutex());
    auto it = factories_.find(name);
    if (it == factories_.end()) {
      std::string known;
      for (const auto& [n, f] : factories_) {
        if (!known.empty()) known += ", ";
        known += n;
      }
      return MakeError(ErrorCode::kNotFound,
                       "camera backend '{}' is not built into this binary (available: {})", name,
                       known.empty() ? "none" : known);
    }
    factory = it->second;
  }
  auto backend = factory();
  if (!backend) {
    return MakeError(ErrorCode::kInternal, "camera backend '{}' factory returned nothing", name);
  }
  return backend;
}

}  // namespace swimcap::capture

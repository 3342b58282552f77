#include "capture/sim/prerender_cache.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include <fmt/format.h>

namespace swimcap::sim {

namespace {

constexpr char kMagic[8] = {'S', 'W', 'S', 'I', 'M', 'C', '0', '1'};
constexpr std::uint64_t kMaxKeyBytes = 1 << 16;

Error IoError(const std::string& what, const std::string& path) {
  return MakeError(ErrorCode::kIo, "pre-render cache {}: {}: {}", path, what, std::strerror(errno));
}

bool ReadAll(int fd, void* buf, std::size_t n, std::uint64_t offset) {
  auto* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, static_cast<off_t>(offset));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r, n -= static_cast<std::size_t>(r), offset += static_cast<std::uint64_t>(r);
  }
  return true;
}

bool WriteAll(int fd, const void* buf, std::size_t n) {
  const auto* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t r = ::write(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r, n -= static_cast<std::size_t>(r);
  }
  return true;
}

// Header check; returns the data offset, or 0 if the file is not a matching cache.
std::uint64_t MatchHeader(int fd, const std::string& key, std::size_t frame_bytes, std::int64_t frame_count,
                          std::int64_t* count_in_file) {
  char magic[8];
  std::uint64_t key_len = 0;
  if (!ReadAll(fd, magic, 8, 0) || std::memcmp(magic, kMagic, 8) != 0) return 0;
  if (!ReadAll(fd, &key_len, 8, 8) || key_len != key.size() || key_len > kMaxKeyBytes) return 0;
  std::string stored(key_len, '\0');
  if (!ReadAll(fd, stored.data(), key_len, 16) || stored != key) return 0;
  std::uint64_t bytes = 0, count = 0;
  if (!ReadAll(fd, &bytes, 8, 16 + key_len) || !ReadAll(fd, &count, 8, 24 + key_len)) return 0;
  if (bytes != frame_bytes || static_cast<std::int64_t>(count) < frame_count) return 0;
  const std::uint64_t data = 32 + key_len;
  const off_t size = ::lseek(fd, 0, SEEK_END);
  if (size < 0 || static_cast<std::uint64_t>(size) != data + bytes * count) return 0;  // truncated
  *count_in_file = static_cast<std::int64_t>(count);
  return data;
}

}  // namespace

std::uint64_t PrerenderCache::KeyHash(const std::string& key) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a 64
  for (unsigned char c : key) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

PrerenderCache::PrerenderCache(int fd, std::string path, std::size_t frame_bytes, std::int64_t frame_count,
                               std::uint64_t data_offset)
    : fd_(fd), path_(std::move(path)), frame_bytes_(frame_bytes), frame_count_(frame_count), data_offset_(data_offset) {}

PrerenderCache::~PrerenderCache() {
  if (fd_ >= 0) ::close(fd_);
}

Result<std::unique_ptr<PrerenderCache>> PrerenderCache::OpenOrBuild(const std::string& dir, const std::string& key,
                                                                    std::size_t frame_bytes, std::int64_t frame_count,
                                                                    const RenderFn& render, bool* built) {
  if (frame_bytes == 0 || frame_count <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "pre-render cache: {} frames of {} bytes", frame_count, frame_bytes);
  }
  if (key.size() > kMaxKeyBytes) return MakeError(ErrorCode::kInvalidArgument, "pre-render cache: key too long");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, "pre-render cache: cannot create {}: {}", dir, ec.message());
  const std::string path = fmt::format("{}/{:016x}.simcache", dir, KeyHash(key));
  *built = false;
  if (int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC); fd >= 0) {
    std::int64_t count = 0;
    if (const std::uint64_t data = MatchHeader(fd, key, frame_bytes, frame_count, &count); data != 0) {
      return std::unique_ptr<PrerenderCache>(new PrerenderCache(fd, path, frame_bytes, count, data));
    }
    ::close(fd);
  }
  const std::string tmp = fmt::format("{}.tmp.{}", path, ::getpid());
  const int out = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (out < 0) return IoError("create", tmp);
  auto fail = [&](Error e) {
    ::close(out);
    ::unlink(tmp.c_str());
    return e;
  };
  const std::uint64_t key_len = key.size(), bytes = frame_bytes, count = static_cast<std::uint64_t>(frame_count);
  if (!WriteAll(out, kMagic, 8) || !WriteAll(out, &key_len, 8) || !WriteAll(out, key.data(), key.size()) ||
      !WriteAll(out, &bytes, 8) || !WriteAll(out, &count, 8)) {
    return fail(IoError("write header", tmp));
  }
  for (std::int64_t k = 0; k < frame_count; ++k) {
    auto frame = render(k);
    if (!frame) return fail(frame.error().Context(fmt::format("pre-rendering frame {}", k)));
    if (frame->size() != frame_bytes) {
      return fail(MakeError(ErrorCode::kInternal, "pre-render cache: frame {} has {} bytes, expected {}", k,
                            frame->size(), frame_bytes));
    }
    if (!WriteAll(out, frame->data(), frame->size())) return fail(IoError("write frame", tmp));
  }
  if (::fsync(out) != 0) return fail(IoError("fsync", tmp));
  ::close(out);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return IoError("rename", path);
  }
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return IoError("open", path);
  *built = true;
  return std::unique_ptr<PrerenderCache>(new PrerenderCache(fd, path, frame_bytes, frame_count, 32 + key_len));
}

Status PrerenderCache::Read(std::int64_t k, std::vector<std::uint8_t>* out) const {
  if (k < 0 || k >= frame_count_) {
    return MakeError(ErrorCode::kNotFound, "pre-render cache {}: frame {} not in [0, {})", path_, k, frame_count_);
  }
  out->resize(frame_bytes_);
  if (!ReadAll(fd_, out->data(), frame_bytes_, data_offset_ + static_cast<std::uint64_t>(k) * frame_bytes_)) {
    return IoError(fmt::format("read frame {}", k), path_);
  }
  return OkStatus();
}

}  // namespace swimcap::sim

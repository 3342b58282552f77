#include "common/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace swimcap {
namespace {

Error SystemError(int err, const std::string& what, const std::string& path) {
  ErrorCode code = ErrorCode::kIo;
  if (err == ENOENT) code = ErrorCode::kNotFound;
  if (err == ENOSPC || err == EDQUOT) code = ErrorCode::kNoSpace;
  return MakeError(code, "{}: {}: {}", path, what, std::strerror(err));
}

// Closes a descriptor on every path out of a function.
class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  /// Closes now and reports close(2)'s error (NFS reports write errors only here).
  int Close() {
    const int rc = ::close(fd_);
    fd_ = -1;
    return rc;
  }

 private:
  int fd_;
};

std::atomic<unsigned> temp_counter{0};

}  // namespace

Result<std::string> ReadFileToString(const std::string& path) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return SystemError(errno, "cannot open", path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return SystemError(errno, "cannot stat", path);
  if (S_ISDIR(st.st_mode)) return MakeError(ErrorCode::kIo, "{}: is a directory", path);
  std::string out;
  if (st.st_size > 0) out.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(fd.get(), buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      return SystemError(errno, "read failed", path);
    }
    if (n == 0) break;
    out.append(buffer, static_cast<std::size_t>(n));
  }
  return out;
}

Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  const std::filesystem::path target(path);
  std::filesystem::path directory = target.parent_path();
  if (directory.empty()) directory = ".";
  const std::string temp = (directory / ("." + target.filename().string() + ".tmp." +
                                         std::to_string(::getpid()) + "." +
                                         std::to_string(temp_counter.fetch_add(1))))
                               .string();
  Fd fd(::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (fd.get() < 0) return SystemError(errno, "cannot create temporary file " + temp, path);
  auto fail = [&](int err, const std::string& what) {
    ::unlink(temp.c_str());
    return SystemError(err, what, path);
  };
  std::size_t written = 0;
  while (written < contents.size()) {
    const ssize_t n = ::write(fd.get(), contents.data() + written, contents.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(errno, "write failed");
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd.get()) != 0) return fail(errno, "fsync failed");
  if (fd.Close() != 0) return fail(errno, "close failed");
  if (::rename(temp.c_str(), path.c_str()) != 0) return fail(errno, "rename failed");
  // The rename is durable only once the directory entry is on disk.
  Fd dir(::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dir.get() < 0) return SystemError(errno, "cannot open directory to fsync", path);
  if (::fsync(dir.get()) != 0) return SystemError(errno, "directory fsync failed", path);
  return OkStatus();
}

}  // namespace swimcap

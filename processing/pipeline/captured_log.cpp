#include "processing/pipeline/captured_log.h"

#include <unistd.h>

#include <cstring>
#include <stdexcept>

namespace swimcap::processing::pipeline {

CapturedLog::CapturedLog(std::function<void(const std::string&)> on_line) : on_line_(std::move(on_line)) {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  read_fd_ = fds[0];
  write_ = ::fdopen(fds[1], "w");
  if (write_ == nullptr) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw std::runtime_error("fdopen failed");
  }
  std::setvbuf(write_, nullptr, _IOLBF, 0);
  reader_ = std::thread([this] {
    std::string pending;
    char buffer[4096];
    for (;;) {
      const ssize_t n = ::read(read_fd_, buffer, sizeof buffer);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      for (ssize_t i = 0; i < n; ++i) {
        const char ch = buffer[i];
        if (ch == '\n' || ch == '\r') {
          if (!pending.empty()) on_line_(pending);
          pending.clear();
        } else {
          pending += ch;
        }
      }
    }
    if (!pending.empty()) on_line_(pending);
  });
}

void CapturedLog::Close() {
  if (write_ != nullptr) {
    std::fclose(write_);
    write_ = nullptr;
  }
  if (reader_.joinable()) reader_.join();
  if (read_fd_ >= 0) {
    ::close(read_fd_);
    read_fd_ = -1;
  }
}

CapturedLog::~CapturedLog() { Close(); }

bool ParseProgressLine(const std::string& line, long* done, long* total) {
  const auto colon = line.rfind(": ");
  const auto slash = line.rfind('/');
  if (colon == std::string::npos || slash == std::string::npos || slash < colon) return false;
  // A terminal bar would be "label [###  ] d/t"; the file form is "label: d/t".
  const std::string a = line.substr(colon + 2, slash - colon - 2);
  const std::string b = line.substr(slash + 1);
  if (a.empty() || b.empty() || a.find_first_not_of("0123456789") != std::string::npos ||
      b.find_first_not_of("0123456789") != std::string::npos)
    return false;
  *done = std::stol(a);
  *total = std::stol(b);
  return true;
}

}  // namespace swimcap::processing::pipeline

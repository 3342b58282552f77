#include "capture/recording/sidecar/frames_csv.h"

#include <charconv>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "common/time.h"

namespace swimcap::capture::recording {

namespace {

constexpr const char* kHeader =
    "index,status,count,segment,sequence,device_ns,host_ns,session_ns,uncertainty_ns,flags";
constexpr int kColumns = 10;
constexpr const char* kColumnNames[kColumns] = {"index",   "status",         "count",
                                                "segment", "sequence",       "device_ns",
                                                "host_ns", "session_ns",     "uncertainty_ns",
                                                "flags"};

std::string TimeField(std::int64_t ns) {
  return ns == kInvalidTimeNs ? std::string() : fmt::format("{}", ns);
}

template <typename T>
bool ParseInt(std::string_view field, T& out) {
  if (field.empty()) return false;
  const char* begin = field.data();
  const char* end = field.data() + field.size();
  auto [ptr, ec] = std::from_chars(begin, end, out);
  return ec == std::errc() && ptr == end;
}

}  // namespace

const char* FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kWritten: return "written";
    case FrameStatus::kDamaged: return "damaged";
    case FrameStatus::kDroppedDevice: return "dropped-device";
    case FrameStatus::kDroppedQueueFull: return "dropped-queue-full";
  }
  return "invalid";
}

Result<FrameStatus> ParseFrameStatus(std::string_view name) {
  for (auto s : {FrameStatus::kWritten, FrameStatus::kDamaged, FrameStatus::kDroppedDevice,
                 FrameStatus::kDroppedQueueFull}) {
    if (name == FrameStatusName(s)) return s;
  }
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown status '{}' (expected written, damaged, dropped-device or "
                   "dropped-queue-full)",
                   name);
}

const char* FramesCsvHeader() { return kHeader; }

std::string FormatFrameRecord(const FrameRecord& r) {
  return fmt::format("{},{},{},{},{},{},{},{},{},{}\n", r.index, FrameStatusName(r.status),
                     r.count, r.segment, r.sequence, TimeField(r.device_ns),
                     TimeField(r.host_ns), TimeField(r.session_ns),
                     TimeField(r.uncertainty_ns), r.flags);
}

Result<FramesCsv> ParseFramesCsv(std::string_view text, const std::string& source) {
  FramesCsv out;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  bool header_seen = false;
  std::int64_t next_index = 0;
  while (pos < text.size()) {
    ++line_no;
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) {
      // A final line without newline was being appended when the writer died.
      out.truncated_tail = true;
      if (!header_seen) {
        return MakeError(ErrorCode::kInvalidArgument, "{}:{}:1: header line is incomplete",
                         source, line_no);
      }
      break;
    }
    std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (!header_seen) {
      if (line != kHeader) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "{}:{}:1: expected header '{}', got '{}'", source, line_no, kHeader,
                         line.substr(0, 200));
      }
      header_seen = true;
      continue;
    }
    if (line.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}:1: empty line", source, line_no);
    }
    std::string_view fields[kColumns];
    std::size_t columns[kColumns] = {};
    int n = 0;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      if (n == kColumns) {
        return MakeError(ErrorCode::kInvalidArgument, "{}:{}:{}: more than {} fields", source,
                         line_no, start, kColumns);
      }
      columns[n] = start + 1;
      fields[n++] = line.substr(start, comma == std::string_view::npos ? line.size() - start
                                                                       : comma - start);
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (n != kColumns) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}:{}: expected {} fields, got {}",
                       source, line_no, line.size() + 1, kColumns, n);
    }
    auto bad = [&](int i, const char* what) {
      return MakeError(ErrorCode::kInvalidArgument, "{}:{}:{}: column '{}': {} '{}'", source,
                       line_no, columns[i], kColumnNames[i], what, fields[i].substr(0, 40));
    };
    FrameRecord r;
    if (!ParseInt(fields[0], r.index) || r.index < -1) return bad(0, "expected an integer >= -1, got");
    auto status = ParseFrameStatus(fields[1]);
    if (!status) return bad(1, "unknown status");
    r.status = *status;
    if (!ParseInt(fields[2], r.count) || r.count == 0) return bad(2, "expected an integer >= 1, got");
    if (!ParseInt(fields[3], r.segment)) return bad(3, "expected an unsigned integer, got");
    if (!ParseInt(fields[4], r.sequence)) return bad(4, "expected an unsigned integer, got");
    std::int64_t* times[4] = {&r.device_ns, &r.host_ns, &r.session_ns, &r.uncertainty_ns};
    for (int t = 0; t < 4; ++t) {
      const int col = 5 + t;
      if (fields[col].empty()) {
        *times[t] = kInvalidTimeNs;
      } else if (!ParseInt(fields[col], *times[t]) || *times[t] == kInvalidTimeNs) {
        return bad(col, "expected nanoseconds (int64) or empty, got");
      }
    }
    if (!ParseInt(fields[9], r.flags)) return bad(9, "expected an unsigned integer, got");
    if (InMedia(r.status) != (r.index >= 0)) {
      return bad(0, InMedia(r.status) ? "a frame in the media needs an index >= 0, got"
                                      : "a dropped frame must have index -1, got");
    }
    if (r.count != 1 && r.status != FrameStatus::kDroppedDevice) {
      return bad(2, "only dropped-device lines may stand for several frames, got");
    }
    if (r.index >= 0) {
      if (r.index != next_index) {
        return bad(0, fmt::format("media indices must be consecutive; expected {}, got",
                                  next_index).c_str());
      }
      ++next_index;
    }
    out.records.push_back(r);
  }
  if (!header_seen) {
    return MakeError(ErrorCode::kInvalidArgument, "{}:1:1: empty file (no header)", source);
  }
  return out;
}

Result<FramesCsv> ReadFramesCsv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "{}: cannot open frames.csv", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, "{}: read error", path);
  const std::string text = ss.str();
  return ParseFramesCsv(text, path);
}

}  // namespace swimcap::capture::recording

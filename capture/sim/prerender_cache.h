// Pre-rendered frames on disk. Motion is deterministic, so a take's frames can be rendered
// ahead and played back with exact pacing: a 2-core machine then runs six PAL cameras in
// real time (rendering alone cannot).
//
// One file per camera take, <dir>/<fnv1a64(key) as 16 hex>.simcache, written atomically
// (temporary file, fsync, rename). Layout: "SWSIMC01", u64 key length, key bytes (checked
// on open, so a hash collision is caught), u64 frame bytes, u64 frame count, then the
// frames back to back (payloads have a fixed size: raw formats and PAL DV).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"

namespace swimcap::sim {

class PrerenderCache {
 public:
  using RenderFn = std::function<Result<std::vector<std::uint8_t>>(std::int64_t frame)>;

  /// Opens the cache for `key` if it holds at least `frame_count` frames of `frame_bytes`;
  /// otherwise renders frames [0, frame_count) with `render` and writes it. `*built` says
  /// which happened.
  static Result<std::unique_ptr<PrerenderCache>> OpenOrBuild(const std::string& dir, const std::string& key,
                                                             std::size_t frame_bytes, std::int64_t frame_count,
                                                             const RenderFn& render, bool* built);
  ~PrerenderCache();
  PrerenderCache(const PrerenderCache&) = delete;
  PrerenderCache& operator=(const PrerenderCache&) = delete;

  std::int64_t frame_count() const { return frame_count_; }
  std::size_t frame_bytes() const { return frame_bytes_; }
  const std::string& path() const { return path_; }
  /// Reads frame k (0 <= k < frame_count) into *out (resized to frame_bytes).
  Status Read(std::int64_t k, std::vector<std::uint8_t>* out) const;

  static std::uint64_t KeyHash(const std::string& key);

 private:
  PrerenderCache(int fd, std::string path, std::size_t frame_bytes, std::int64_t frame_count, std::uint64_t data_offset);
  int fd_;
  std::string path_;
  std::size_t frame_bytes_;
  std::int64_t frame_count_;
  std::uint64_t data_offset_;
};

}  // namespace swimcap::sim

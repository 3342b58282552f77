// manifest.json: one per take per node (docs/file-formats.md "Take manifest").
//
// Written when the take starts (state "recording") and rewritten atomically when it stops
// (state "stopped" or "failed"), so a reader always finds a complete JSON document; after a
// crash it still says "recording" and the frames.csv files are the record of what was kept.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace swimcap::capture::recording {

inline constexpr int kManifestVersion = 1;

struct ManifestFormat {
  std::string pixel_format;  ///< capture::PixelFormatName
  int width = 0;
  int height = 0;
  int rate_num = 0;
  int rate_den = 1;
  std::string field_order;   ///< capture::FieldOrderName
  bool operator==(const ManifestFormat&) const = default;
};

struct ManifestDrops {
  std::uint64_t device = 0;      ///< frames missing from the device sequence
  std::uint64_t queue_full = 0;  ///< frames discarded because the writer queue was full
  std::uint64_t damaged = 0;     ///< frames written but flagged incomplete by the camera
  bool operator==(const ManifestDrops&) const = default;
};

struct ManifestCamera {
  std::string name;       ///< from the node config; file names start with it
  std::string backend;
  std::string device_id;
  std::string model;
  std::string vendor;
  std::string serial;
  ManifestFormat format;
  std::string container;  ///< "matroska" or "dv"
  std::string codec;      ///< "ffv1", "rawvideo", "mjpeg" or "dv"
  std::vector<std::string> files;  ///< media files in order, relative to the manifest
  std::string frames_csv;          ///< relative to the manifest
  std::uint64_t frames_written = 0;  ///< including damaged ones
  ManifestDrops drops;
  std::int64_t first_session_ns = 0;  ///< kInvalidTimeNs (null in JSON) until known
  std::int64_t last_session_ns = 0;
  std::string status;  ///< "recording", "ok" or "error"
  std::string error;   ///< set when status is "error"
  bool operator==(const ManifestCamera&) const = default;
};

/// How this node's monotonic clock was mapped to the session timebase during the take.
struct ManifestClock {
  std::string mapping;          ///< "identity" (standalone) or the sync method's name
  std::string session_clock;    ///< what the session timebase is, e.g. "host-monotonic"
  std::int64_t offset_ns = 0;   ///< session - monotonic at the start of the take
  std::int64_t uncertainty_ns = 0;
  std::string samples_file;     ///< clock-sync exchange samples beside the manifest, or ""
  bool operator==(const ManifestClock&) const = default;
};

struct Manifest {
  int version = kManifestVersion;
  std::string take;
  std::string node;
  std::string state;  ///< "recording", "stopped" or "failed"
  std::string software_version;
  std::string created_utc;  ///< ISO-8601, wall clock, informational
  std::int64_t start_session_ns = 0;  ///< T0: first kept frame has session time >= T0
  std::int64_t stop_session_ns = 0;   ///< T1 (kInvalidTimeNs until stopped)
  ManifestClock clock;
  std::vector<ManifestCamera> cameras;
  bool operator==(const Manifest&) const = default;

  const ManifestCamera* Find(const std::string& camera) const;
};

std::string ManifestToJson(const Manifest& manifest);
/// Errors read "<source>: <json path>: <what>" or "<source>:<line>:<column>: <what>".
Result<Manifest> ParseManifest(std::string_view text, const std::string& source);
Result<Manifest> ReadManifest(const std::string& path);

/// Writes the manifest so a reader sees the old or the new file, never a mix: temp file
/// in the same folder, fsync, rename, fsync of the folder. kNoSpace on a full disk.
Status WriteManifest(const std::string& path, const Manifest& manifest);

}  // namespace swimcap::capture::recording

// Whole-file reads and crash-safe whole-file writes, for the small files swimcap writes in
// one go (manifests, rig files, session summaries).
//
// WriteFileAtomically: write a temporary file in the same directory, fsync it, rename it
// over the target, fsync the directory. After a crash (kill -9, power loss) the target is
// either the old file or the new one, never half of either (POSIX rename(2) atomicity plus
// ext4/xfs ordering once both fsyncs returned).
#pragma once

#include <string>
#include <string_view>

#include "common/result.h"

namespace swimcap {

/// Reads a whole file. Errors: kNotFound when it does not exist, kIo otherwise; the
/// message names the file and the system error.
Result<std::string> ReadFileToString(const std::string& path);

/// Replaces `path` with `contents` atomically (see above); mode 0644 for a new file.
/// Errors: kNoSpace on ENOSPC/EDQUOT, kIo otherwise; no temporary file is left behind.
Status WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace swimcap

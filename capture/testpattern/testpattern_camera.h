// The "testpattern" camera backend: synthetic cameras for trying the recorder without
// hardware (users: `swimcap-client record --list`; tests: injected faults).
//
// Frames are moving bars plus the frame number in every pixel row's first bytes, delivered
// in real time on the grab thread at the format's rate; host_time is each frame's
// scheduled instant on CLOCK_MONOTONIC, device_time is sequence x period on the
// camera's own clock. Any PixelFormat works; DV and MJPEG frames are real bitstreams
// encoded once at Open() with libavcodec (dvvideo: PAL 720x576 or NTSC 720x480 only).
//
// Device options (node config camera table, all optional, non-negative integers):
//   devices       how many devices Enumerate() lists (default 2; ids "0", "1", ...)
//   drop_every    every N-th frame is lost "in the device": a sequence gap (default 0 = off)
//   damage_every  every N-th frame is flagged kFrameDamaged (default 0)
//   fail_after    after N frames the camera reports kDisconnected and stops (default 0)
//   burst         deliver frames in bursts of N at once (their times stay regular):
//                 overloads a small writer queue on purpose (default 0 = off)
#pragma once

#include "capture/camera.h"

namespace swimcap::capture::testpattern {

/// Creates a test-pattern camera directly (tests that do not go through the registry).
Result<std::unique_ptr<Camera>> CreateTestPatternCamera(const std::string& device_id,
                                                       const DeviceOptions& options);

}  // namespace swimcap::capture::testpattern

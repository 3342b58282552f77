// bench_recording: what one capture node sustains, as ratios against baselines measured
// in the same run (the machine is shared; absolute numbers wander).
//
//  1. Write throughput: raw PAL frames through the Matroska writer with the recorder's
//     commit cadence (cluster end + fdatasync every 25 frames), as a ratio of
//     `dd bs=1M conv=fdatasync` on the same disk.
//  2. CPU per stream: writer CPU time per second of PAL video (DV passthrough, FFV1 with the
//     default 2 slice threads, rawvideo), as a fraction of one core.
//  3. Streams without drops: N real-time test-pattern PAL cameras recorded for 3 s by one
//     TakeRecorder; the largest N with zero queue-full drops (DV passthrough and FFV1).
//
// usage: bench_recording [DIR]   (DIR defaults to $TMPDIR or /tmp)
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "capture/recording/media_writer.h"
#include "capture/recording/take_recorder.h"
#include "capture/testpattern/testpattern_camera.h"

namespace fs = std::filesystem;
using namespace swimcap;
using namespace swimcap::capture;
using namespace swimcap::capture::recording;

namespace {

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

double WallSeconds() { return ToSeconds(NowMonotonic() - MonotonicTime::FromNs(0)); }

/// MB/s of dd writing `mib` MiB with a final fdatasync.
double DdMegabytesPerSecond(const fs::path& dir, int mib) {
  const fs::path file = dir / "dd.bin";
  const std::string cmd = fmt::format("dd if=/dev/zero of={} bs=1M count={} conv=fdatasync status=none", file.string(), mib);
  const double t0 = WallSeconds();
  const int rc = std::system(cmd.c_str());
  const double t1 = WallSeconds();
  fs::remove(file);
  if (rc != 0) return 0;
  return mib * 1.048576 / (t1 - t0);
}

Frame PalFrame(PixelFormat pf) {
  Format f{pf, 720, 576, 25, 1, FieldOrder::kBottomFirst};
  auto cam = testpattern::CreateTestPatternCamera("0", {});
  // Real payloads (DV bitstream, pattern pixels) from the test-pattern camera.
  struct Grab : FrameSink {
    Frame frame;
    bool got = false;
    void OnFrame(Frame&& fr) override {
      if (!got) frame = std::move(fr);
      got = true;
    }
    void OnEvent(const CameraEvent&) override {}
  } grab;
  (void)(*cam)->Open(f);
  (void)(*cam)->Start(&grab);
  while (!grab.got) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  (void)(*cam)->Stop();
  return std::move(grab.frame);
}

struct WriteResult {
  double mb_per_s = 0;
  double cpu_per_video_second = 0;  // cores
};

WriteResult TimeWriter(const fs::path& dir, PixelFormat pf, VideoCodec codec, int frames) {
  const Frame frame = PalFrame(pf);
  const fs::path file = dir / fmt::format("bench_{}.{}", VideoCodecName(codec), codec == VideoCodec::kDv ? "dv" : "mkv");
  fs::remove(file);
  MediaWriterOptions options;
  options.codec = codec;
  auto writer = OpenMediaWriter(file.string(), frame.format, options);
  if (!writer) {
    fmt::print("  {}: {}\n", VideoCodecName(codec), writer.error().ToString());
    return {};
  }
  const double c0 = ThreadCpuSeconds(), t0 = WallSeconds();
  for (int i = 0; i < frames; ++i) {
    if (!(*writer)->Write(frame, static_cast<std::int64_t>(i) * 40000).ok()) break;
    if ((i + 1) % 25 == 0) {
      (void)(*writer)->Flush();
      (void)(*writer)->Sync();
    }
  }
  (void)(*writer)->Close();
  const double c1 = ThreadCpuSeconds(), t1 = WallSeconds();
  WriteResult r;
  r.mb_per_s = static_cast<double>((*writer)->bytes_written()) / 1e6 / (t1 - t0);
  r.cpu_per_video_second = (c1 - c0) / (frames / 25.0);
  fs::remove(file);
  return r;
}

/// Records n real-time PAL test-pattern cameras for `seconds`; returns queue-full + device drops.
std::uint64_t RecordStreams(const fs::path& dir, int n, PixelFormat pf, int seconds, double* cpu_cores) {
  static int take_no = 0;
  std::vector<std::unique_ptr<Camera>> cams;
  std::vector<TakeCamera> take_cams;
  for (int i = 0; i < n; ++i) {
    auto cam = testpattern::CreateTestPatternCamera(std::to_string(i), {});
    if (!(*cam)->Open(Format{pf, 720, 576, 25, 1, FieldOrder::kBottomFirst}).ok()) return 1;
    take_cams.push_back(TakeCamera{fmt::format("cam{}", i), cam->get(), {}});
    cams.push_back(std::move(*cam));
  }
  IdentityClockMapping clock;
  TakeOptions opts;
  opts.output_root = dir.string();
  opts.take = fmt::format("bench{}", take_no++);
  opts.node = "node";
  opts.expected_seconds = seconds;
  opts.reserve_bytes = 64 << 20;
  TakeRecorder rec(opts, std::move(take_cams), &clock);
  if (Status st = rec.Arm(); !st) {
    fmt::print("  {}\n", st.error().ToString());
    return 1;
  }
  const SessionTime t0 = clock.ToSession(NowMonotonic() + Milliseconds(200)).time;
  (void)rec.Start(t0);
  (void)rec.Stop(t0 + Seconds(seconds));
  const double c0 = ThreadCpuSeconds();
  const MonotonicTime deadline = clock.ToLocal(t0 + Seconds(seconds)) + Seconds(3);
  while (!rec.AllDone() && NowMonotonic() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  auto result = rec.Finish();
  const double c1 = ThreadCpuSeconds();
  if (cpu_cores) *cpu_cores = (c1 - c0) / (seconds + 0.2);
  std::uint64_t drops = 0;
  std::uint64_t written = 0;
  if (result) {
    for (const auto& c : result->manifest.cameras) {
      drops += c.drops.queue_full + c.drops.device;
      written += c.frames_written;
    }
  } else {
    drops = 1;
  }
  // A stream that could not keep up may also show as missing frames rather than drops.
  if (written + 2 * static_cast<std::uint64_t>(n) < static_cast<std::uint64_t>(n) * 25 * seconds) drops += 1;
  fs::remove_all(dir / opts.take);
  return drops;
}

}  // namespace

int main(int argc, char** argv) {
  const char* tmp = std::getenv("TMPDIR");
  const fs::path base = argc > 1 ? fs::path(argv[1]) : fs::path(tmp ? tmp : "/tmp");
  const fs::path dir = base / fmt::format("bench_recording_{}", ::getpid());
  fs::create_directories(dir);
  fmt::print("bench_recording in {} ({} hardware threads)\n", dir.string(), std::thread::hardware_concurrency());

  const double dd = DdMegabytesPerSecond(dir, 256);
  fmt::print("baseline dd bs=1M conv=fdatasync: {:.0f} MB/s\n", dd);
  const WriteResult raw = TimeWriter(dir, PixelFormat::kYuv420p, VideoCodec::kRawvideo, 250);
  const WriteResult dv = TimeWriter(dir, PixelFormat::kDv, VideoCodec::kDv, 500);
  const WriteResult ffv1 = TimeWriter(dir, PixelFormat::kYuv420p, VideoCodec::kFfv1, 100);
  fmt::print("write throughput / dd:  rawvideo .mkv {:.2f}   DV .dv {:.2f}\n", raw.mb_per_s / dd, dv.mb_per_s / dd);
  fmt::print("writer CPU per PAL stream (cores, 1.0 = one core busy):\n");
  fmt::print("  DV passthrough {:.3f}   rawvideo {:.3f}   FFV1 (2 slice threads) {:.3f}\n", dv.cpu_per_video_second,
             raw.cpu_per_video_second, ffv1.cpu_per_video_second);

  for (auto [pf, label, cap] : {std::tuple{PixelFormat::kDv, "DV passthrough", 16}, std::tuple{PixelFormat::kYuv420p, "FFV1", 12}}) {
    int best = 0;
    double cores = 0;
    for (int n = 1; n <= cap; n = n < 4 ? n + 1 : n + 2) {
      double c = 0;
      const std::uint64_t drops = RecordStreams(dir, n, pf, 3, &c);
      fmt::print("  {} x{}: {} dropped, {:.2f} cores (recorder + test-pattern cameras)\n", label, n, drops, c);
      if (drops > 0) break;
      best = n;
      cores = c;
    }
    fmt::print("streams without drops, {}: {} (at {:.2f} cores)\n", label, best, cores);
  }
  fs::remove_all(dir);
  return 0;
}

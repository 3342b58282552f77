// bench_deinterlace: bobbing a PAL DV file (ffmpeg-made, 4 s, bottom field first) with
// swimcap's Bobber (decode through OpenCV/FFmpeg, luma, bwdif or yadif send_field in a
// libavfilter graph) vs the ffmpeg command line doing decode + the same filter to a null
// sink, both single-threaded, in the same run: ratio of fields/s; and field-native
// extraction (ExtractField) against the same baseline.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <sched.h>
#include <unistd.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "processing/deinterlace/deinterlace.h"

using namespace swimcap;
using namespace swimcap::processing::deinterlace;

int main() {
  cv::setNumThreads(1);
  // One core for everything, the ffmpeg child included (it inherits the affinity): OpenCV's
  // FFmpeg reader would otherwise decode with a thread per core.
  cpu_set_t allowed;
  if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) {
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
      if (CPU_ISSET(cpu, &allowed)) {
        cpu_set_t one;
        CPU_ZERO(&one);
        CPU_SET(cpu, &one);
        sched_setaffinity(0, sizeof one, &one);
        break;
      }
  }
  const auto dir = std::filesystem::temp_directory_path() / ("bench_deint_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string dv = (dir / "x.dv").string();
  const std::string make = "ffmpeg -v error -y -f lavfi -i testsrc=size=720x576:rate=25 -t 4 -vf setfield=bff "
                           "-c:v dvvideo -pix_fmt yuv420p " + dv;
  if (std::system(make.c_str()) != 0) {
    std::fprintf(stderr, "bench_deinterlace: ffmpeg could not make %s\n", dv.c_str());
    return 1;
  }
  const capture::FieldOrder order = ProbeFieldOrder(dv);
  // Decodes the file and hands every luma frame to `use`; returns fields/s.
  const auto ours = [&](Filter filter, bool bob) {
    const auto t0 = std::chrono::steady_clock::now();
    long fields = 0;
    cv::VideoCapture video(dv, cv::CAP_FFMPEG);
    cv::Mat frame, gray;
    std::unique_ptr<Bobber> bobber;
    const auto [first, second] = FieldsInTimeOrder(order);
    while (video.read(frame)) {
      cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
      if (!bob) {
        fields += ExtractField(gray, first).rows > 0 ? 1 : 0;
        fields += ExtractField(gray, second).rows > 0 ? 1 : 0;
        continue;
      }
      if (!bobber) bobber = std::make_unique<Bobber>(filter, gray.cols, gray.rows, CV_8UC1, order);
      fields += static_cast<long>(bobber->Push(gray).size());
    }
    if (bobber) fields += static_cast<long>(bobber->Flush().size());
    return fields / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const auto cli = [&](const char* filter) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string command = "ffmpeg -v error -threads 1 -filter_threads 1 -i " + dv + " -vf " + filter +
                                "=mode=send_field -f null - 2>/dev/null";
    if (std::system(command.c_str()) != 0) {
      std::fprintf(stderr, "bench_deinterlace: ffmpeg %s failed\n", filter);
      std::exit(1);
    }
    return 200.0 / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  // ffmpeg's own start-up: open the file and decode one frame.
  const auto startup = [&] {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string command = "ffmpeg -v error -threads 1 -i " + dv + " -frames:v 1 -f null - 2>/dev/null";
    if (std::system(command.c_str()) != 0) std::exit(1);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  // Interleaved rounds, the fastest of each: both see the same machine load.
  double bwdif = 0, yadif = 0, native = 0, cli_bwdif = 0, cli_yadif = 0, start_s = 1e9;
  for (int round = 0; round < 3; ++round) {
    bwdif = std::max(bwdif, ours(Filter::kBwdif, true));
    cli_bwdif = std::max(cli_bwdif, cli("bwdif"));
    yadif = std::max(yadif, ours(Filter::kYadif, true));
    cli_yadif = std::max(cli_yadif, cli("yadif"));
    native = std::max(native, ours(Filter::kBwdif, false));
    start_s = std::min(start_s, startup());
  }
  std::filesystem::remove_all(dir);
  std::printf("bench_deinterlace: PAL DV 4 s (200 fields, %s), one core, fastest of 3 interleaved rounds\n",
              capture::FieldOrderName(order));
  std::printf("  bwdif: swimcap Bobber (decode+luma+bwdif) %.1f fields/s, ffmpeg CLI %.1f fields/s, ratio %.2f\n", bwdif,
              cli_bwdif, bwdif / cli_bwdif);
  std::printf("  yadif: swimcap Bobber %.1f fields/s, ffmpeg CLI %.1f fields/s, ratio %.2f\n", yadif, cli_yadif,
              yadif / cli_yadif);
  std::printf("  field-native (decode+luma+both fields) %.1f fields/s, ratio %.2f to the ffmpeg CLI bwdif\n", native,
              native / cli_bwdif);
  const double cli_bwdif_run = 200.0 / (200.0 / cli_bwdif - start_s);
  std::printf("  ffmpeg start-up (open + one frame) %.0f ms; the CLI bwdif without it %.1f fields/s, ratio %.2f\n",
              start_s * 1e3, cli_bwdif_run, bwdif / cli_bwdif_run);
  return 0;
}

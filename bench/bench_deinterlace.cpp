// bench_deinterlace: bobbing a PAL DV file (ffmpeg-made, 4 s, bottom field first) with
// swimcap's Bobber (decode through OpenCV/FFmpeg, luma, bwdif send_field in a libavfilter
// graph) vs the ffmpeg command line doing decode + bwdif=mode=send_field to a null sink,
// both single-threaded, in the same run: ratio of fields/s.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <unistd.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "processing/deinterlace/deinterlace.h"

using namespace swimcap;
using namespace swimcap::processing::deinterlace;

int main() {
  cv::setNumThreads(1);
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
  auto t0 = std::chrono::steady_clock::now();
  long fields = 0;
  {
    cv::VideoCapture video(dv, cv::CAP_FFMPEG);
    cv::Mat frame, gray;
    std::unique_ptr<Bobber> bob;
    while (video.read(frame)) {
      cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
      if (!bob) bob = std::make_unique<Bobber>(Filter::kBwdif, gray.cols, gray.rows, CV_8UC1, order);
      fields += static_cast<long>(bob->Push(gray).size());
    }
    if (bob) fields += static_cast<long>(bob->Flush().size());
  }
  const double ours = fields / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t0 = std::chrono::steady_clock::now();
  const std::string cli = "ffmpeg -v error -threads 1 -filter_threads 1 -i " + dv +
                          " -vf bwdif=mode=send_field -f null - 2>/dev/null";
  if (std::system(cli.c_str()) != 0) {
    std::fprintf(stderr, "bench_deinterlace: ffmpeg bwdif failed\n");
    return 1;
  }
  const double theirs = 200.0 / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::filesystem::remove_all(dir);
  std::printf("bench_deinterlace: PAL DV 4 s (%ld fields, %s), 1 thread\n", fields, capture::FieldOrderName(order));
  std::printf("  swimcap Bobber (decode+luma+bwdif) %.1f fields/s, ffmpeg CLI bwdif %.1f fields/s, ratio %.2f\n", ours,
              theirs, ours / theirs);
  return 0;
}

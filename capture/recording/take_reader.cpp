#include "capture/recording/take_reader.h"

#include <cstring>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libswscale/swscale.h>
}

#include <fmt/format.h>

namespace swimcap::capture::recording {

namespace {

std::string AvError(int err) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(err, buf, sizeof(buf));
  return buf;
}

/// One open media file: demuxer + decoder of its first video stream.
class MediaFile {
 public:
  ~MediaFile() {
    if (dec_) avcodec_free_context(&dec_);
    if (ic_) avformat_close_input(&ic_);
    if (pkt_) av_packet_free(&pkt_);
    if (frame_) av_frame_free(&frame_);
  }

  Status Open(const std::string& path, bool decode) {
    path_ = path;
    int ret = avformat_open_input(&ic_, path.c_str(), nullptr, nullptr);
    if (ret < 0) return MakeError(ErrorCode::kIo, "{}: cannot open media: {}", path, AvError(ret));
    ret = avformat_find_stream_info(ic_, nullptr);
    if (ret < 0) return MakeError(ErrorCode::kIo, "{}: cannot read stream info: {}", path, AvError(ret));
    stream_ = av_find_best_stream(ic_, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
    if (stream_ < 0) return MakeError(ErrorCode::kInvalidArgument, "{}: no video stream", path);
    pkt_ = av_packet_alloc();
    frame_ = av_frame_alloc();
    if (!decode) return OkStatus();
    const AVCodecParameters* par = ic_->streams[stream_]->codecpar;
    const AVCodec* codec = avcodec_find_decoder(par->codec_id);
    if (!codec) return MakeError(ErrorCode::kUnsupported, "{}: no decoder for {}", path, avcodec_get_name(par->codec_id));
    dec_ = avcodec_alloc_context3(codec);
    avcodec_parameters_to_context(dec_, par);
    // Slice threads only: our media are intra-only (FFV1, DV, MJPEG), one packet gives one
    // picture at once. Frame threads (DV's default) hold pictures back (EAGAIN), and
    // draining them ends the decoder: every later frame failed with "End of file".
    dec_->thread_count = 2;
    dec_->thread_type = FF_THREAD_SLICE;
    ret = avcodec_open2(dec_, codec, nullptr);
    if (ret < 0) return MakeError(ErrorCode::kUnsupported, "{}: cannot open decoder: {}", path, AvError(ret));
    return OkStatus();
  }

  /// Next video packet; false at the end (or at a truncated tail).
  bool NextPacket() {
    while (true) {
      av_packet_unref(pkt_);
      const int ret = av_read_frame(ic_, pkt_);
      if (ret < 0) return false;
      if (pkt_->stream_index == stream_) return true;
    }
  }

  std::int64_t PacketPtsUs() const {
    const AVRational tb = ic_->streams[stream_]->time_base;
    const std::int64_t ts = pkt_->pts != AV_NOPTS_VALUE ? pkt_->pts : pkt_->dts;
    return ts == AV_NOPTS_VALUE ? 0 : av_rescale_q(ts, tb, AVRational{1, 1000000});
  }

  /// Decodes the current packet (intra-only codecs: one packet, one picture).
  Result<AVFrame*> Decode() {
    int ret = avcodec_send_packet(dec_, pkt_);
    if (ret < 0) return MakeError(ErrorCode::kIo, "{}: decoding failed: {}", path_, AvError(ret));
    ret = avcodec_receive_frame(dec_, frame_);
    if (ret == AVERROR(EAGAIN))
      return MakeError(ErrorCode::kIo, "{}: decoding failed: the decoder gave no picture for the packet", path_);
    if (ret < 0) return MakeError(ErrorCode::kIo, "{}: decoding failed: {}", path_, AvError(ret));
    return frame_;
  }

 private:
  std::string path_;
  AVFormatContext* ic_ = nullptr;
  AVCodecContext* dec_ = nullptr;
  AVPacket* pkt_ = nullptr;
  AVFrame* frame_ = nullptr;
  int stream_ = -1;
};

class TakeCameraReader final : public CameraReader {
 public:
  TakeCameraReader(std::string folder, ManifestCamera camera, FramesCsv frames, DecodeTo to)
      : folder_(std::move(folder)), camera_(std::move(camera)), frames_(std::move(frames)), to_(to) {}
  ~TakeCameraReader() override {
    if (sws_) sws_freeContext(sws_);
  }

  const FramesCsv& frames() const override { return frames_; }

  Result<bool> Next(DecodedFrame& out) override {
    while (line_ < frames_.records.size() && !InMedia(frames_.records[line_].status)) ++line_;
    if (line_ >= frames_.records.size()) return false;
    const FrameRecord& r = frames_.records[line_];
    const std::size_t csv_line = line_ + 2;  // 1-based, after the header
    ++line_;
    if (r.segment >= camera_.files.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "{}/{}:{}: segment {} but the manifest lists {} media file(s)",
                       folder_, camera_.frames_csv, csv_line, r.segment, camera_.files.size());
    }
    if (!file_ || r.segment != segment_) {
      if (file_ && r.segment < segment_) {
        return MakeError(ErrorCode::kInvalidArgument, "{}/{}:{}: segment goes backwards", folder_, camera_.frames_csv, csv_line);
      }
      file_ = std::make_unique<MediaFile>();
      segment_ = r.segment;
      SWIMCAP_RETURN_IF_ERROR(file_->Open(folder_ + "/" + camera_.files[segment_], true));
    }
    if (!file_->NextPacket()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}/{}: ends before frame index {} that {}:{} says it holds",
                       folder_, camera_.files[segment_], r.index, camera_.frames_csv, csv_line);
    }
    SWIMCAP_ASSIGN_OR_RETURN(AVFrame* picture, file_->Decode());
    out.record = r;
    out.pts_us = file_->PacketPtsUs();
    SWIMCAP_RETURN_IF_ERROR(Convert(picture, out));
    return true;
  }

 private:
  Status Convert(const AVFrame* picture, DecodedFrame& out) {
    const AVPixelFormat dst = to_ == DecodeTo::kGray ? AV_PIX_FMT_GRAY8 : AV_PIX_FMT_YUV420P;
    const int w = picture->width, h = picture->height;
    sws_ = sws_getCachedContext(sws_, w, h, static_cast<AVPixelFormat>(picture->format), w, h, dst,
                                SWS_POINT | SWS_ACCURATE_RND, nullptr, nullptr, nullptr);
    if (!sws_) return MakeError(ErrorCode::kUnsupported, "cannot convert decoded pictures of camera {}", camera_.name);
    out.width = w;
    out.height = h;
    out.format = to_ == DecodeTo::kGray ? PixelFormat::kMono8 : PixelFormat::kYuv420p;
    out.data.resize(static_cast<std::size_t>(av_image_get_buffer_size(dst, w, h, 1)));
    std::uint8_t* dst_data[4] = {};
    int dst_linesize[4] = {};
    av_image_fill_arrays(dst_data, dst_linesize, out.data.data(), dst, w, h, 1);
    sws_scale(sws_, picture->data, picture->linesize, 0, h, dst_data, dst_linesize);
    return OkStatus();
  }

  std::string folder_;
  ManifestCamera camera_;
  FramesCsv frames_;
  DecodeTo to_;
  std::size_t line_ = 0;
  std::unique_ptr<MediaFile> file_;
  std::uint32_t segment_ = 0;
  SwsContext* sws_ = nullptr;
};

}  // namespace

Result<TakeReader> TakeReader::Open(const std::string& folder) {
  TakeReader reader;
  reader.folder_ = folder;
  SWIMCAP_ASSIGN_OR_RETURN(reader.manifest_, ReadManifest(folder + "/manifest.json"));
  return reader;
}

std::vector<std::string> TakeReader::cameras() const {
  std::vector<std::string> names;
  for (const auto& c : manifest_.cameras) names.push_back(c.name);
  return names;
}

Result<FramesCsv> TakeReader::ReadFrames(const std::string& camera) const {
  const ManifestCamera* c = manifest_.Find(camera);
  if (!c) return MakeError(ErrorCode::kNotFound, "{}/manifest.json: no camera '{}'", folder_, camera);
  return ReadFramesCsv(folder_ + "/" + c->frames_csv);
}

Result<std::unique_ptr<CameraReader>> TakeReader::OpenCamera(const std::string& camera, DecodeTo to) const {
  const ManifestCamera* c = manifest_.Find(camera);
  if (!c) return MakeError(ErrorCode::kNotFound, "{}/manifest.json: no camera '{}'", folder_, camera);
  SWIMCAP_ASSIGN_OR_RETURN(FramesCsv frames, ReadFramesCsv(folder_ + "/" + c->frames_csv));
  return std::unique_ptr<CameraReader>(new TakeCameraReader(folder_, *c, std::move(frames), to));
}

Result<std::int64_t> CountMediaFrames(const std::string& path) {
  MediaFile file;
  SWIMCAP_RETURN_IF_ERROR(file.Open(path, false));
  std::int64_t n = 0;
  while (file.NextPacket()) ++n;
  return n;
}

}  // namespace swimcap::capture::recording

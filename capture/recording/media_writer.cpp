#include "capture/recording/media_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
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

ErrorCode CodeForErrno(int err) {
  return (err == ENOSPC || err == EDQUOT) ? ErrorCode::kNoSpace : ErrorCode::kIo;
}

AVPixelFormat AvPixelFormat(PixelFormat f) {
  switch (f) {
    case PixelFormat::kMono8: return AV_PIX_FMT_GRAY8;
    case PixelFormat::kRgb24: return AV_PIX_FMT_RGB24;
    case PixelFormat::kBgr24: return AV_PIX_FMT_BGR24;
    case PixelFormat::kYuv420p: return AV_PIX_FMT_YUV420P;
    case PixelFormat::kYuyv422: return AV_PIX_FMT_YUYV422;
    case PixelFormat::kUyvy422: return AV_PIX_FMT_UYVY422;
    case PixelFormat::kMjpeg:
    case PixelFormat::kDv: return AV_PIX_FMT_NONE;
  }
  return AV_PIX_FMT_NONE;
}

/// FFV1 stores gray, 4:2:0 and 4:2:2 planar and BGR0 natively; packed input is converted
/// losslessly to one of those.
AVPixelFormat Ffv1PixelFormat(PixelFormat f) {
  switch (f) {
    case PixelFormat::kMono8: return AV_PIX_FMT_GRAY8;
    case PixelFormat::kYuv420p: return AV_PIX_FMT_YUV420P;
    case PixelFormat::kRgb24:
    case PixelFormat::kBgr24: return AV_PIX_FMT_BGR0;
    case PixelFormat::kYuyv422:
    case PixelFormat::kUyvy422: return AV_PIX_FMT_YUV422P;
    default: return AV_PIX_FMT_NONE;
  }
}

AVFieldOrder AvFieldOrder(FieldOrder o) {
  switch (o) {
    case FieldOrder::kProgressive: return AV_FIELD_PROGRESSIVE;
    case FieldOrder::kTopFirst: return AV_FIELD_TT;
    case FieldOrder::kBottomFirst: return AV_FIELD_BB;
    case FieldOrder::kUnknown: return AV_FIELD_UNKNOWN;
  }
  return AV_FIELD_UNKNOWN;
}

Status WriteAll(int fd, const std::uint8_t* data, std::size_t size, const std::string& path) {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, data + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      return MakeError(CodeForErrno(err), "{}: write failed: {}", path, std::strerror(err));
    }
    done += static_cast<std::size_t>(n);
  }
  return OkStatus();
}

Result<int> CreateFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    return MakeError(err == EEXIST ? ErrorCode::kAlreadyExists : CodeForErrno(err),
                     "{}: cannot create: {}", path, std::strerror(err));
  }
  return fd;
}

// ---------------------------------------------------------------------------------------
class DvWriter final : public MediaWriter {
 public:
  DvWriter(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  ~DvWriter() override { Abandon(); }

  Status Write(const Frame& frame, std::int64_t) override {
    if (!error_.ok()) return error_;
    if (frame.data.empty()) {
      return error_ = MakeError(ErrorCode::kInvalidArgument, "{}: empty DV frame", path_);
    }
    error_ = WriteAll(fd_, frame.data.data(), frame.data.size(), path_);
    if (error_.ok()) bytes_ += frame.data.size();
    return error_;
  }
  Status Flush() override { return error_; }  // write(2) already handed it to the kernel
  Status Sync() override {
    if (!error_.ok()) return error_;
    if (::fdatasync(fd_) != 0) {
      const int err = errno;
      error_ = MakeError(CodeForErrno(err), "{}: fdatasync failed: {}", path_, std::strerror(err));
    }
    return error_;
  }
  Status Close() override {
    Status st = Sync();
    Abandon();
    return st;
  }
  void Abandon() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  std::uint64_t bytes_written() const override { return bytes_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t bytes_ = 0;
  Status error_;
};

// ---------------------------------------------------------------------------------------
class MatroskaWriter final : public MediaWriter {
 public:
  MatroskaWriter(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  ~MatroskaWriter() override {
    Abandon();
  }

  Status Init(const Format& format, const MediaWriterOptions& options) {
    format_ = format;
    codec_ = options.codec;
    int ret = avformat_alloc_output_context2(&oc_, nullptr, "matroska", path_.c_str());
    if (ret < 0 || !oc_) return Fail("cannot create Matroska muxer", ret);
    constexpr int kIoBuffer = 1 << 16;
    auto* buffer = static_cast<unsigned char*>(av_malloc(kIoBuffer));
    if (!buffer) return Fail("out of memory", AVERROR(ENOMEM));
    // Our own AVIO on our own descriptor: write errors keep their errno (ENOSPC), and the
    // descriptor is there for fdatasync.
    pb_ = avio_alloc_context(buffer, kIoBuffer, 1, this, nullptr, &MatroskaWriter::WritePacket,
                             &MatroskaWriter::SeekPacket);
    if (!pb_) {
      av_free(buffer);
      return Fail("out of memory", AVERROR(ENOMEM));
    }
    oc_->pb = pb_;
    oc_->flags |= AVFMT_FLAG_CUSTOM_IO;
    av_dict_set(&oc_->metadata, "encoder_note", "swimcap: PTS are session time", 0);

    st_ = avformat_new_stream(oc_, nullptr);
    if (!st_) return Fail("cannot add stream", AVERROR(ENOMEM));
    st_->time_base = AVRational{1, 1000000};
    st_->avg_frame_rate = AVRational{format.rate_num, format.rate_den};
    AVCodecParameters* par = st_->codecpar;
    par->codec_type = AVMEDIA_TYPE_VIDEO;
    par->width = format.width;
    par->height = format.height;
    par->field_order = AvFieldOrder(format.field_order);

    if (codec_ == VideoCodec::kFfv1) {
      SWIMCAP_RETURN_IF_ERROR(InitFfv1(format, options));
    } else if (codec_ == VideoCodec::kRawvideo) {
      par->codec_id = AV_CODEC_ID_RAWVIDEO;
      par->format = AvPixelFormat(format.pixel_format);
      par->codec_tag = avcodec_pix_fmt_to_codec_tag(static_cast<AVPixelFormat>(par->format));
      frame_bytes_ = FrameBytes(format);
    } else if (codec_ == VideoCodec::kMjpeg) {
      par->codec_id = AV_CODEC_ID_MJPEG;
      par->format = AV_PIX_FMT_YUVJ422P;
    } else {
      return Fail("codec not supported in Matroska", AVERROR(EINVAL));
    }

    AVDictionary* opts = nullptr;
    av_dict_set_int(&opts, "cluster_time_limit", options.cluster_time_limit_ms, 0);
    av_dict_set_int(&opts, "cluster_size_limit", options.cluster_size_limit_bytes, 0);
    ret = avformat_write_header(oc_, &opts);
    av_dict_free(&opts);
    if (ret < 0) return Fail("cannot write Matroska header", ret);
    return Flush();
  }

  Status Write(const Frame& frame, std::int64_t pts_us) override {
    if (!error_.ok()) return error_;
    if (codec_ == VideoCodec::kFfv1) return Encode(frame, pts_us);
    if (codec_ == VideoCodec::kRawvideo && frame.data.size() != frame_bytes_) {
      return error_ = MakeError(ErrorCode::kInvalidArgument, "{}: frame has {} bytes, format {} needs {}",
                                path_, frame.data.size(), format_.ToString(), frame_bytes_);
    }
    if (frame.data.empty()) {
      return error_ = MakeError(ErrorCode::kInvalidArgument, "{}: empty frame", path_);
    }
    AVPacket* pkt = av_packet_alloc();
    if (!pkt) return Fail("out of memory", AVERROR(ENOMEM));
    int ret = av_new_packet(pkt, static_cast<int>(frame.data.size()));
    if (ret < 0) {
      av_packet_free(&pkt);
      return Fail("out of memory", ret);
    }
    std::memcpy(pkt->data, frame.data.data(), frame.data.size());
    pkt->flags |= AV_PKT_FLAG_KEY;
    pkt->pts = pkt->dts = pts_us;
    pkt->duration = format_.FramePeriod().count() / 1000;
    Status st = Mux(pkt, AVRational{1, 1000000});
    av_packet_free(&pkt);
    return st;
  }

  Status Flush() override {
    if (!error_.ok()) return error_;
    // A null packet makes the Matroska muxer end its cluster (AVFMT_ALLOW_FLUSH).
    int ret = av_write_frame(oc_, nullptr);
    if (ret < 0) return Fail("flush failed", ret);
    avio_flush(pb_);
    if (pb_->error < 0) return Fail("flush failed", pb_->error);
    return error_;
  }

  Status Sync() override {
    if (!error_.ok()) return error_;
    if (::fdatasync(fd_) != 0) {
      const int err = errno;
      error_ = MakeError(CodeForErrno(err), "{}: fdatasync failed: {}", path_, std::strerror(err));
    }
    return error_;
  }

  Status Close() override {
    if (error_.ok() && enc_) {
      // Drain the encoder (FFV1 with slice threads holds nothing, but be exact).
      int ret = avcodec_send_frame(enc_, nullptr);
      if (ret >= 0) (void)ReceivePackets();
    }
    if (error_.ok() && oc_) {
      int ret = av_write_trailer(oc_);
      if (ret < 0) (void)Fail("cannot write Matroska trailer", ret);
      else avio_flush(pb_);
      if (error_.ok() && pb_->error < 0) (void)Fail("cannot write Matroska trailer", pb_->error);
    }
    Status st = error_.ok() ? Sync() : error_;
    Abandon();
    return st;
  }

  void Abandon() override {
    if (enc_) avcodec_free_context(&enc_);
    if (sws_) sws_freeContext(sws_);
    sws_ = nullptr;
    if (av_frame_) av_frame_free(&av_frame_);
    if (oc_) {
      avformat_free_context(oc_);
      oc_ = nullptr;
    }
    if (pb_) {
      av_freep(&pb_->buffer);
      avio_context_free(&pb_);
    }
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

  std::uint64_t bytes_written() const override { return bytes_; }

 private:
  Status InitFfv1(const Format& format, const MediaWriterOptions& options) {
    const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_FFV1);
    if (!codec) return Fail("this FFmpeg has no FFV1 encoder", AVERROR_ENCODER_NOT_FOUND);
    enc_ = avcodec_alloc_context3(codec);
    if (!enc_) return Fail("out of memory", AVERROR(ENOMEM));
    const AVPixelFormat in = AvPixelFormat(format.pixel_format);
    const AVPixelFormat out = Ffv1PixelFormat(format.pixel_format);
    if (out == AV_PIX_FMT_NONE) return Fail("pixel format cannot be stored as FFV1", AVERROR(EINVAL));
    enc_->width = format.width;
    enc_->height = format.height;
    enc_->pix_fmt = out;
    enc_->time_base = AVRational{1, 1000000};
    enc_->framerate = AVRational{format.rate_num, format.rate_den};
    enc_->field_order = AvFieldOrder(format.field_order);
    enc_->level = 3;
    enc_->gop_size = 1;
    enc_->slices = options.ffv1_slices;
    enc_->thread_count = options.ffv1_threads;
    enc_->thread_type = FF_THREAD_SLICE;
    if (oc_->oformat->flags & AVFMT_GLOBALHEADER) enc_->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    av_opt_set_int(enc_->priv_data, "slicecrc", 1, 0);
    int ret = avcodec_open2(enc_, codec, nullptr);
    if (ret < 0) return Fail("cannot open FFV1 encoder", ret);
    ret = avcodec_parameters_from_context(st_->codecpar, enc_);
    if (ret < 0) return Fail("cannot set stream parameters", ret);
    st_->codecpar->field_order = AvFieldOrder(format.field_order);
    av_frame_ = av_frame_alloc();
    if (!av_frame_) return Fail("out of memory", AVERROR(ENOMEM));
    av_frame_->format = out;
    av_frame_->width = format.width;
    av_frame_->height = format.height;
    if (in != out) {
      sws_ = sws_getContext(format.width, format.height, in, format.width, format.height, out,
                            SWS_POINT | SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT, nullptr, nullptr, nullptr);
      if (!sws_) return Fail("cannot convert pixel format", AVERROR(EINVAL));
      ret = av_frame_get_buffer(av_frame_, 0);
      if (ret < 0) return Fail("out of memory", ret);
    }
    in_format_ = in;
    frame_bytes_ = FrameBytes(format);
    return OkStatus();
  }

  Status Encode(const Frame& frame, std::int64_t pts_us) {
    if (frame.data.size() != frame_bytes_) {
      return error_ = MakeError(ErrorCode::kInvalidArgument, "{}: frame has {} bytes, format {} needs {}",
                                path_, frame.data.size(), format_.ToString(), frame_bytes_);
    }
    std::uint8_t* src_data[4] = {};
    int src_linesize[4] = {};
    av_image_fill_arrays(src_data, src_linesize, frame.data.data(), in_format_, format_.width,
                         format_.height, 1);
    AVFrame* f = av_frame_;
    if (sws_) {
      int ret = av_frame_make_writable(f);
      if (ret < 0) return Fail("out of memory", ret);
      sws_scale(sws_, src_data, src_linesize, 0, format_.height, f->data, f->linesize);
    } else {
      // Encode straight from the frame's buffer: no copy.
      for (int i = 0; i < 4; ++i) {
        f->data[i] = src_data[i];
        f->linesize[i] = src_linesize[i];
      }
    }
    f->pts = pts_us;
    f->interlaced_frame = format_.field_order == FieldOrder::kTopFirst ||
                          format_.field_order == FieldOrder::kBottomFirst;
    f->top_field_first = format_.field_order == FieldOrder::kTopFirst;
    int ret = avcodec_send_frame(enc_, f);
    if (!sws_) {
      for (int i = 0; i < 4; ++i) f->data[i] = nullptr;
    }
    if (ret < 0) return Fail("FFV1 encoding failed", ret);
    return ReceivePackets();
  }

  Status ReceivePackets() {
    AVPacket* pkt = av_packet_alloc();
    if (!pkt) return Fail("out of memory", AVERROR(ENOMEM));
    while (error_.ok()) {
      int ret = avcodec_receive_packet(enc_, pkt);
      if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) break;
      if (ret < 0) {
        (void)Fail("FFV1 encoding failed", ret);
        break;
      }
      pkt->duration = format_.FramePeriod().count() / 1000;
      (void)Mux(pkt, enc_->time_base);
      av_packet_unref(pkt);
    }
    av_packet_free(&pkt);
    return error_;
  }

  Status Mux(AVPacket* pkt, AVRational from) {
    pkt->stream_index = 0;
    av_packet_rescale_ts(pkt, from, st_->time_base);
    const int ret = av_write_frame(oc_, pkt);
    if (ret < 0) return Fail("cannot write frame", ret);
    return error_;
  }

  Status Fail(const char* what, int averr) {
    if (!error_.ok()) return error_;
    if (io_errno_ != 0) {
      error_ = MakeError(CodeForErrno(io_errno_), "{}: {}: {}", path_, what, std::strerror(io_errno_));
    } else {
      error_ = MakeError(averr == AVERROR(ENOSPC) ? ErrorCode::kNoSpace : ErrorCode::kIo, "{}: {}: {}",
                         path_, what, AvError(averr));
    }
    return error_;
  }

  static int WritePacket(void* opaque, std::uint8_t* buf, int size) {
    auto* self = static_cast<MatroskaWriter*>(opaque);
    std::size_t done = 0;
    while (done < static_cast<std::size_t>(size)) {
      const ssize_t n = ::write(self->fd_, buf + done, static_cast<std::size_t>(size) - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        self->io_errno_ = errno;
        return AVERROR(self->io_errno_);
      }
      done += static_cast<std::size_t>(n);
    }
    self->bytes_ += static_cast<std::uint64_t>(size);
    return size;
  }

  static std::int64_t SeekPacket(void* opaque, std::int64_t offset, int whence) {
    auto* self = static_cast<MatroskaWriter*>(opaque);
    if (whence == AVSEEK_SIZE) {
      const off_t cur = ::lseek(self->fd_, 0, SEEK_CUR);
      const off_t end = ::lseek(self->fd_, 0, SEEK_END);
      ::lseek(self->fd_, cur, SEEK_SET);
      return end;
    }
    const off_t r = ::lseek(self->fd_, static_cast<off_t>(offset), whence & ~AVSEEK_FORCE);
    return r < 0 ? AVERROR(errno) : static_cast<std::int64_t>(r);
  }

  std::string path_;
  int fd_ = -1;
  int io_errno_ = 0;
  Format format_;
  VideoCodec codec_ = VideoCodec::kFfv1;
  AVFormatContext* oc_ = nullptr;
  AVIOContext* pb_ = nullptr;
  AVStream* st_ = nullptr;
  AVCodecContext* enc_ = nullptr;
  AVFrame* av_frame_ = nullptr;
  SwsContext* sws_ = nullptr;
  AVPixelFormat in_format_ = AV_PIX_FMT_NONE;
  std::size_t frame_bytes_ = 0;
  std::uint64_t bytes_ = 0;
  Status error_;
};

}  // namespace

const char* VideoCodecName(VideoCodec codec) {
  switch (codec) {
    case VideoCodec::kFfv1: return "ffv1";
    case VideoCodec::kRawvideo: return "rawvideo";
    case VideoCodec::kMjpeg: return "mjpeg";
    case VideoCodec::kDv: return "dv";
  }
  return "invalid";
}

Result<VideoCodec> ParseVideoCodec(const std::string& name) {
  for (auto c : {VideoCodec::kFfv1, VideoCodec::kRawvideo, VideoCodec::kMjpeg, VideoCodec::kDv}) {
    if (name == VideoCodecName(c)) return c;
  }
  return MakeError(ErrorCode::kInvalidArgument, "unknown codec '{}' (expected ffv1, rawvideo, mjpeg or dv)",
                   name);
}

Result<VideoCodec> CodecFor(const Format& format, VideoCodec requested) {
  if (format.pixel_format == PixelFormat::kDv) return VideoCodec::kDv;
  if (format.pixel_format == PixelFormat::kMjpeg) return VideoCodec::kMjpeg;
  if (requested == VideoCodec::kMjpeg || requested == VideoCodec::kDv) {
    return MakeError(ErrorCode::kUnsupported, "codec '{}' is passthrough only; the camera delivers {}",
                     VideoCodecName(requested), PixelFormatName(format.pixel_format));
  }
  return requested;
}

const char* MediaExtension(VideoCodec codec) { return codec == VideoCodec::kDv ? ".dv" : ".mkv"; }

Result<std::unique_ptr<MediaWriter>> OpenMediaWriter(const std::string& path, const Format& format,
                                                     const MediaWriterOptions& options) {
  SWIMCAP_RETURN_IF_ERROR(format.Check());
  SWIMCAP_ASSIGN_OR_RETURN(VideoCodec codec, CodecFor(format, options.codec));
  SWIMCAP_ASSIGN_OR_RETURN(int fd, CreateFile(path));
  if (codec == VideoCodec::kDv) return std::unique_ptr<MediaWriter>(new DvWriter(path, fd));
  auto writer = std::make_unique<MatroskaWriter>(path, fd);
  MediaWriterOptions opts = options;
  opts.codec = codec;
  if (auto st = writer->Init(format, opts); !st) {
    writer->Abandon();
    ::unlink(path.c_str());
    return st.error();
  }
  return std::unique_ptr<MediaWriter>(std::move(writer));
}

}  // namespace swimcap::capture::recording

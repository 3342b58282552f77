#include "capture/sim/dv_encoder.h"

#include <cstring>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/error.h>
#include <libavutil/frame.h>
#include <libavutil/imgutils.h>
}

namespace swimcap::sim {

namespace {

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

struct CodecDeleter {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct FrameDeleter {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct PacketDeleter {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};

constexpr std::size_t kYuvBytes = DvEncoder::kWidth * DvEncoder::kHeight * 3 / 2;

}  // namespace

struct DvEncoder::State {
  std::unique_ptr<AVCodecContext, CodecDeleter> codec;
  std::unique_ptr<AVFrame, FrameDeleter> frame;
  std::unique_ptr<AVPacket, PacketDeleter> packet;
  std::int64_t pts = 0;
};

DvEncoder::DvEncoder(std::unique_ptr<State> state) : state_(std::move(state)) {}
DvEncoder::~DvEncoder() = default;

Result<std::unique_ptr<DvEncoder>> DvEncoder::Create() {
  const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_DVVIDEO);
  if (codec == nullptr) return MakeError(ErrorCode::kUnsupported, "libavcodec has no dvvideo encoder");
  auto state = std::make_unique<State>();
  state->codec.reset(avcodec_alloc_context3(codec));
  state->frame.reset(av_frame_alloc());
  state->packet.reset(av_packet_alloc());
  if (!state->codec || !state->frame || !state->packet) {
    return MakeError(ErrorCode::kResourceExhausted, "dv encoder: out of memory");
  }
  AVCodecContext* c = state->codec.get();
  c->width = kWidth;
  c->height = kHeight;
  c->pix_fmt = AV_PIX_FMT_YUV420P;
  c->time_base = AVRational{1, 25};
  c->framerate = AVRational{25, 1};
  c->sample_aspect_ratio = AVRational{16, 15};  // PAL 4:3
  c->field_order = AV_FIELD_BB;
  c->flags |= AV_CODEC_FLAG_INTERLACED_DCT;
  c->thread_count = 1;  // the caller parallelizes across cameras
  if (int rc = avcodec_open2(c, codec, nullptr); rc < 0) {
    return MakeError(ErrorCode::kUnsupported, "dv encoder: avcodec_open2: {}", AvError(rc));
  }
  AVFrame* f = state->frame.get();
  f->format = AV_PIX_FMT_YUV420P;
  f->width = kWidth;
  f->height = kHeight;
  if (int rc = av_frame_get_buffer(f, 0); rc < 0) {
    return MakeError(ErrorCode::kResourceExhausted, "dv encoder: frame buffer: {}", AvError(rc));
  }
  return std::unique_ptr<DvEncoder>(new DvEncoder(std::move(state)));
}

Result<std::vector<std::uint8_t>> DvEncoder::Encode(const std::vector<std::uint8_t>& yuv420p) {
  if (yuv420p.size() != kYuvBytes) {
    return MakeError(ErrorCode::kInvalidArgument, "dv encoder: expected {} bytes of yuv420p 720x576, got {}",
                     kYuvBytes, yuv420p.size());
  }
  AVFrame* f = state_->frame.get();
  if (int rc = av_frame_make_writable(f); rc < 0) {
    return MakeError(ErrorCode::kInternal, "dv encoder: frame not writable: {}", AvError(rc));
  }
  const std::uint8_t* src = yuv420p.data();
  for (int plane = 0; plane < 3; ++plane) {
    const int w = plane == 0 ? kWidth : kWidth / 2;
    const int h = plane == 0 ? kHeight : kHeight / 2;
    for (int y = 0; y < h; ++y) std::memcpy(f->data[plane] + y * f->linesize[plane], src + y * w, w);
    src += static_cast<std::size_t>(w) * h;
  }
#ifdef AV_FRAME_FLAG_INTERLACED
  f->flags |= AV_FRAME_FLAG_INTERLACED;
  f->flags &= ~AV_FRAME_FLAG_TOP_FIELD_FIRST;
#else
  f->interlaced_frame = 1;
  f->top_field_first = 0;
#endif
  f->pts = state_->pts++;
  AVCodecContext* c = state_->codec.get();
  if (int rc = avcodec_send_frame(c, f); rc < 0) {
    return MakeError(ErrorCode::kInternal, "dv encoder: send_frame: {}", AvError(rc));
  }
  AVPacket* p = state_->packet.get();
  if (int rc = avcodec_receive_packet(c, p); rc < 0) {
    return MakeError(ErrorCode::kInternal, "dv encoder: receive_packet: {}", AvError(rc));
  }
  std::vector<std::uint8_t> out(p->data, p->data + p->size);
  av_packet_unref(p);
  if (out.size() != kPalFrameBytes) {
    return MakeError(ErrorCode::kInternal, "dv encoder: DIF frame of {} bytes, expected {}", out.size(),
                     kPalFrameBytes);
  }
  return out;
}

Result<DecodedDv> DecodeDvFrame(const std::vector<std::uint8_t>& dif) {
  const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_DVVIDEO);
  if (codec == nullptr) return MakeError(ErrorCode::kUnsupported, "libavcodec has no dvvideo decoder");
  std::unique_ptr<AVCodecContext, CodecDeleter> c(avcodec_alloc_context3(codec));
  std::unique_ptr<AVFrame, FrameDeleter> f(av_frame_alloc());
  std::unique_ptr<AVPacket, PacketDeleter> p(av_packet_alloc());
  if (!c || !f || !p) return MakeError(ErrorCode::kResourceExhausted, "dv decoder: out of memory");
  c->thread_count = 1;
  if (int rc = avcodec_open2(c.get(), codec, nullptr); rc < 0) {
    return MakeError(ErrorCode::kUnsupported, "dv decoder: avcodec_open2: {}", AvError(rc));
  }
  if (av_new_packet(p.get(), static_cast<int>(dif.size())) < 0) {
    return MakeError(ErrorCode::kResourceExhausted, "dv decoder: packet");
  }
  std::memcpy(p->data, dif.data(), dif.size());
  if (int rc = avcodec_send_packet(c.get(), p.get()); rc < 0) {
    return MakeError(ErrorCode::kInvalidArgument, "dv decoder: {} byte frame rejected: {}", dif.size(), AvError(rc));
  }
  if (int rc = avcodec_receive_frame(c.get(), f.get()); rc < 0) {
    return MakeError(ErrorCode::kInvalidArgument, "dv decoder: no picture: {}", AvError(rc));
  }
  if (f->format != AV_PIX_FMT_YUV420P) {
    return MakeError(ErrorCode::kUnsupported, "dv decoder: pixel format {} is not yuv420p", f->format);
  }
  DecodedDv out;
  out.width = f->width;
  out.height = f->height;
#ifdef AV_FRAME_FLAG_INTERLACED
  out.interlaced = (f->flags & AV_FRAME_FLAG_INTERLACED) != 0;
  out.top_field_first = (f->flags & AV_FRAME_FLAG_TOP_FIELD_FIRST) != 0;
#else
  out.interlaced = f->interlaced_frame != 0;
  out.top_field_first = f->top_field_first != 0;
#endif
  for (int plane = 0; plane < 3; ++plane) {
    const int w = plane == 0 ? f->width : f->width / 2;
    const int h = plane == 0 ? f->height : f->height / 2;
    for (int y = 0; y < h; ++y) {
      const std::uint8_t* row = f->data[plane] + y * f->linesize[plane];
      out.yuv420p.insert(out.yuv420p.end(), row, row + w);
    }
  }
  return out;
}

}  // namespace swimcap::sim

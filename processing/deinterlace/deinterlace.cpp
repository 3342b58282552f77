#include "processing/deinterlace/deinterlace.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavfilter/buffersink.h>
#include <libavfilter/buffersrc.h>
#include <libavfilter/avfilter.h>
#include <libavformat/avformat.h>
#include <libavutil/frame.h>
#include <libavutil/opt.h>
}

#include "processing/io/input_error.h"

namespace swimcap::processing::deinterlace {

const char* FilterName(Filter filter) { return filter == Filter::kYadif ? "yadif" : "bwdif"; }

Filter ParseFilter(const std::string& name) {
  if (name == "yadif") return Filter::kYadif;
  if (name == "bwdif") return Filter::kBwdif;
  throw OptionsError("filter", fmt::format("expected yadif or bwdif, got '{}'", name));
}

namespace {
std::string AvError(int err) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(err, buf, sizeof buf);
  return buf;
}
}  // namespace

struct Bobber::Graph {
  AVFilterGraph* graph = nullptr;
  AVFilterContext* src = nullptr;
  AVFilterContext* sink = nullptr;
  AVFrame* in = nullptr;
  AVFrame* out = nullptr;
  ~Graph() {
    av_frame_free(&in);
    av_frame_free(&out);
    avfilter_graph_free(&graph);
  }
};

Bobber::Bobber(Filter filter, int width, int height, int type, capture::FieldOrder order)
    : graph_(std::make_unique<Graph>()), width_(width), height_(height), type_(type), order_(order) {
  if (order != capture::FieldOrder::kBottomFirst && order != capture::FieldOrder::kTopFirst)
    throw std::invalid_argument("deinterlace: bobbing needs an interlaced field order (top-first or bottom-first)");
  if (type != CV_8UC1 && type != CV_8UC3) throw std::invalid_argument("deinterlace: frames must be CV_8UC1 or CV_8UC3");
  if (width < 4 || height < 4) throw std::invalid_argument("deinterlace: frame too small");
  // Colour goes through as planar GBR: yadif and bwdif have no packed-RGB path, and a
  // format the filter lacks would be converted behind our back (and come out planar).
  const AVPixelFormat pix = type == CV_8UC1 ? AV_PIX_FMT_GRAY8 : AV_PIX_FMT_GBRP;
  Graph& g = *graph_;
  g.graph = avfilter_graph_alloc();
  g.in = av_frame_alloc();
  g.out = av_frame_alloc();
  if (!g.graph || !g.in || !g.out) throw std::runtime_error("deinterlace: out of memory");
  // One thread: per-camera jobs run in parallel, and results must not depend on slicing.
  g.graph->nb_threads = 1;
  const std::string args = fmt::format("video_size={}x{}:pix_fmt={}:time_base=1/25:pixel_aspect=1/1", width, height,
                                       static_cast<int>(pix));
  int err = avfilter_graph_create_filter(&g.src, avfilter_get_by_name("buffer"), "in", args.c_str(), nullptr, g.graph);
  if (err < 0) throw std::runtime_error("deinterlace: buffer source: " + AvError(err));
  err = avfilter_graph_create_filter(&g.sink, avfilter_get_by_name("buffersink"), "out", nullptr, nullptr, g.graph);
  if (err < 0) throw std::runtime_error("deinterlace: buffer sink: " + AvError(err));
  const AVPixelFormat sink_formats[] = {pix, AV_PIX_FMT_NONE};
  err = av_opt_set_int_list(g.sink, "pix_fmts", sink_formats, AV_PIX_FMT_NONE, AV_OPT_SEARCH_CHILDREN);
  if (err < 0) throw std::runtime_error("deinterlace: buffer sink format: " + AvError(err));
  AVFilterContext* deint = nullptr;
  // parity=auto: the order set on every pushed frame; deint=all: every frame is interlaced.
  err = avfilter_graph_create_filter(&deint, avfilter_get_by_name(FilterName(filter)), "deint",
                                     "mode=send_field:parity=auto:deint=all", nullptr, g.graph);
  if (err < 0) throw std::runtime_error(fmt::format("deinterlace: {}: {}", FilterName(filter), AvError(err)));
  if ((err = avfilter_link(g.src, 0, deint, 0)) < 0 || (err = avfilter_link(deint, 0, g.sink, 0)) < 0 ||
      (err = avfilter_graph_config(g.graph, nullptr)) < 0)
    throw std::runtime_error("deinterlace: graph: " + AvError(err));
}

Bobber::~Bobber() = default;

std::vector<cv::Mat> Bobber::Drain() {
  std::vector<cv::Mat> fields;
  Graph& g = *graph_;
  for (;;) {
    const int err = av_buffersink_get_frame(g.sink, g.out);
    if (err == AVERROR(EAGAIN) || err == AVERROR_EOF) break;
    if (err < 0) throw std::runtime_error("deinterlace: " + AvError(err));
    if (g.out->format != (type_ == CV_8UC1 ? AV_PIX_FMT_GRAY8 : AV_PIX_FMT_GBRP) || g.out->width != width_ ||
        g.out->height != height_)
      throw std::runtime_error("deinterlace: the filter returned another picture format or size");
    cv::Mat field(height_, width_, type_);
    const std::size_t w = static_cast<std::size_t>(width_);
    if (type_ == CV_8UC1) {
      for (int r = 0; r < height_; ++r)
        std::memcpy(field.ptr(r), g.out->data[0] + static_cast<std::ptrdiff_t>(r) * g.out->linesize[0], w);
    } else {
      for (int r = 0; r < height_; ++r) {  // GBRP planes: data[0] G, data[1] B, data[2] R
        const std::uint8_t* gp = g.out->data[0] + static_cast<std::ptrdiff_t>(r) * g.out->linesize[0];
        const std::uint8_t* bp = g.out->data[1] + static_cast<std::ptrdiff_t>(r) * g.out->linesize[1];
        const std::uint8_t* rp = g.out->data[2] + static_cast<std::ptrdiff_t>(r) * g.out->linesize[2];
        std::uint8_t* dst = field.ptr(r);
        for (std::size_t c = 0; c < w; ++c) dst[3 * c] = bp[c], dst[3 * c + 1] = gp[c], dst[3 * c + 2] = rp[c];
      }
    }
    fields.push_back(field);
    av_frame_unref(g.out);
  }
  return fields;
}

std::vector<cv::Mat> Bobber::Push(const cv::Mat& frame) {
  if (frame.rows != height_ || frame.cols != width_ || frame.type() != type_)
    throw std::invalid_argument(fmt::format("deinterlace: frame {}x{} type {} differs from the stream's {}x{} type {}",
                                            frame.cols, frame.rows, frame.type(), width_, height_, type_));
  Graph& g = *graph_;
  g.in->format = type_ == CV_8UC1 ? AV_PIX_FMT_GRAY8 : AV_PIX_FMT_GBRP;
  g.in->width = width_;
  g.in->height = height_;
  int err = av_frame_get_buffer(g.in, 0);
  if (err < 0) throw std::runtime_error("deinterlace: " + AvError(err));
  const std::size_t w = static_cast<std::size_t>(width_);
  if (type_ == CV_8UC1) {
    for (int r = 0; r < height_; ++r)
      std::memcpy(g.in->data[0] + static_cast<std::ptrdiff_t>(r) * g.in->linesize[0], frame.ptr(r), w);
  } else {
    for (int r = 0; r < height_; ++r) {
      std::uint8_t* gp = g.in->data[0] + static_cast<std::ptrdiff_t>(r) * g.in->linesize[0];
      std::uint8_t* bp = g.in->data[1] + static_cast<std::ptrdiff_t>(r) * g.in->linesize[1];
      std::uint8_t* rp = g.in->data[2] + static_cast<std::ptrdiff_t>(r) * g.in->linesize[2];
      const std::uint8_t* src = frame.ptr(r);
      for (std::size_t c = 0; c < w; ++c) bp[c] = src[3 * c], gp[c] = src[3 * c + 1], rp[c] = src[3 * c + 2];
    }
  }
  g.in->interlaced_frame = 1;
  g.in->top_field_first = order_ == capture::FieldOrder::kTopFirst ? 1 : 0;
  g.in->pts = pts_++;
  err = av_buffersrc_add_frame(g.src, g.in);  // takes the buffer references, resets g.in
  av_frame_unref(g.in);
  if (err < 0) throw std::runtime_error("deinterlace: push: " + AvError(err));
  return Drain();
}

std::vector<cv::Mat> Bobber::Flush() {
  const int err = av_buffersrc_add_frame(graph_->src, nullptr);
  if (err < 0 && err != AVERROR_EOF) throw std::runtime_error("deinterlace: flush: " + AvError(err));
  return Drain();
}

cv::Mat ExtractField(const cv::Mat& frame, Field field) {
  if (field == Field::kFrame) return frame.clone();
  const int offset = field == Field::kBottom ? 1 : 0;
  const int rows = (frame.rows - offset + 1) / 2;
  cv::Mat out(rows, frame.cols, frame.type());
  for (int r = 0; r < rows; ++r) frame.row(2 * r + offset).copyTo(out.row(r));
  return out;
}

std::pair<Field, Field> FieldsInTimeOrder(capture::FieldOrder order) {
  if (order == capture::FieldOrder::kTopFirst) return {Field::kTop, Field::kBottom};
  if (order == capture::FieldOrder::kBottomFirst) return {Field::kBottom, Field::kTop};
  throw std::invalid_argument("FieldsInTimeOrder: not an interlaced order");
}

capture::FieldOrder ProbeFieldOrder(const std::string& path) {
  AVFormatContext* fmt_ctx = nullptr;
  int err = avformat_open_input(&fmt_ctx, path.c_str(), nullptr, nullptr);
  if (err < 0) throw std::runtime_error(fmt::format("{}: cannot open: {}", path, AvError(err)));
  struct Closer {
    AVFormatContext** f;
    AVCodecContext* c = nullptr;
    AVPacket* p = nullptr;
    AVFrame* fr = nullptr;
    ~Closer() {
      av_frame_free(&fr);
      av_packet_free(&p);
      avcodec_free_context(&c);
      avformat_close_input(f);
    }
  } closer{&fmt_ctx};
  if ((err = avformat_find_stream_info(fmt_ctx, nullptr)) < 0)
    throw std::runtime_error(fmt::format("{}: no stream info: {}", path, AvError(err)));
  const int stream = av_find_best_stream(fmt_ctx, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  if (stream < 0) throw std::runtime_error(fmt::format("{}: no video stream", path));
  const AVCodecParameters* par = fmt_ctx->streams[stream]->codecpar;
  const AVCodec* codec = avcodec_find_decoder(par->codec_id);
  if (!codec) throw std::runtime_error(fmt::format("{}: no decoder for the video stream", path));
  closer.c = avcodec_alloc_context3(codec);
  closer.p = av_packet_alloc();
  closer.fr = av_frame_alloc();
  if (!closer.c || !closer.p || !closer.fr) throw std::runtime_error("out of memory");
  avcodec_parameters_to_context(closer.c, par);
  if ((err = avcodec_open2(closer.c, codec, nullptr)) < 0)
    throw std::runtime_error(fmt::format("{}: cannot open decoder: {}", path, AvError(err)));
  while (av_read_frame(fmt_ctx, closer.p) >= 0) {
    if (closer.p->stream_index == stream) {
      err = avcodec_send_packet(closer.c, closer.p);
      av_packet_unref(closer.p);
      if (err < 0) throw std::runtime_error(fmt::format("{}: decode: {}", path, AvError(err)));
      if (avcodec_receive_frame(closer.c, closer.fr) == 0) {
        if (!closer.fr->interlaced_frame) return capture::FieldOrder::kProgressive;
        return closer.fr->top_field_first ? capture::FieldOrder::kTopFirst : capture::FieldOrder::kBottomFirst;
      }
    } else {
      av_packet_unref(closer.p);
    }
  }
  switch (par->field_order) {
    case AV_FIELD_PROGRESSIVE: return capture::FieldOrder::kProgressive;
    case AV_FIELD_TT:
    case AV_FIELD_TB: return capture::FieldOrder::kTopFirst;
    case AV_FIELD_BB:
    case AV_FIELD_BT: return capture::FieldOrder::kBottomFirst;
    default: return capture::FieldOrder::kUnknown;
  }
}

double Psnr(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) throw std::invalid_argument("Psnr: pictures differ in size or type");
  const double psnr = cv::PSNR(a, b);
  return std::isfinite(psnr) ? std::min(psnr, 99.0) : 99.0;
}

}  // namespace swimcap::processing::deinterlace

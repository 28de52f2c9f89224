#include "render/video_writer.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::render {

namespace fs = std::filesystem;

namespace {

std::string AvError(int code) {
  std::array<char, AV_ERROR_MAX_STRING_SIZE> text{};
  av_strerror(code, text.data(), text.size());
  return text.data();
}

void Check(int code, const fs::path& out, const char* what) {
  if (code < 0) core::Fail(core::ErrorKind::kIo, "{}: {}: {}", out.string(), what, AvError(code));
}

}  // namespace

int FramesPerSecond(double seconds_per_step) {
  return std::clamp(static_cast<int>(std::lround(1.0 / seconds_per_step)), 1, 240);
}

struct VideoWriter::Impl {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* scale = nullptr;
  bool header_written = false, finished = false;

  ~Impl() {
    sws_freeContext(scale);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&codec);
    if (format != nullptr) {
      if (format->pb != nullptr) avio_closep(&format->pb);
      avformat_free_context(format);
    }
  }
};

VideoWriter::VideoWriter(const fs::path& out, const VideoOptions& options)
    : impl_(std::make_unique<Impl>()), out_(out), options_(options) {
  av_log_set_level(AV_LOG_ERROR);  // the encoders' statistics are not for pbac's stderr
  PBAC_CHECK(options.width > 0 && options.height > 0 && options.width % 2 == 0 &&
                 options.height % 2 == 0 && options.fps > 0,
             "video {} x {} at {} fps", options.width, options.height, options.fps);
  png_ = out.string().ends_with('/') || fs::is_directory(out);
  Impl& v = *impl_;
  const AVCodec* encoder = nullptr;
  if (png_) {
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) core::Fail(core::ErrorKind::kIo, "{}: cannot create the folder: {}", out.string(), ec.message());
    encoder = avcodec_find_encoder(AV_CODEC_ID_PNG);
  } else {
    Check(avformat_alloc_output_context2(&v.format, nullptr, nullptr, out.c_str()), out,
          "no container for this file name (expected .mp4, .mkv, ...)");
    encoder = avcodec_find_encoder_by_name("libx264");
    if (encoder == nullptr) encoder = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  }
  if (encoder == nullptr) {
    core::Fail(core::ErrorKind::kIo, "{}: FFmpeg has no {} encoder (Debian: libavcodec59)",
               out.string(), png_ ? "PNG" : "H.264 or MPEG-4");
  }
  v.codec = avcodec_alloc_context3(encoder);
  v.codec->width = options.width;
  v.codec->height = options.height;
  v.codec->time_base = {1, options.fps};
  v.codec->framerate = {options.fps, 1};
  v.codec->pix_fmt = png_ ? AV_PIX_FMT_RGB24 : AV_PIX_FMT_YUV420P;
  if (!png_) {
    v.codec->gop_size = 2 * options.fps;
    // No B-frames: with them MP4's edit list hides the first frame from some decoders, and a
    // policy video gains little from them.
    v.codec->max_b_frames = 0;
    if (v.format->oformat->flags & AVFMT_GLOBALHEADER) v.codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    if (std::string(encoder->name) == "libx264") av_opt_set(v.codec->priv_data, "preset", "veryfast", 0);
    else v.codec->bit_rate = 4'000'000;
  }
  Check(avcodec_open2(v.codec, encoder, nullptr), out, "cannot open the encoder");
  v.frame = av_frame_alloc();
  v.packet = av_packet_alloc();
  v.frame->format = v.codec->pix_fmt;
  v.frame->width = options.width;
  v.frame->height = options.height;
  Check(av_frame_get_buffer(v.frame, 0), out, "cannot allocate a frame");
  if (!png_) {
    v.stream = avformat_new_stream(v.format, nullptr);
    v.stream->time_base = v.codec->time_base;
    Check(avcodec_parameters_from_context(v.stream->codecpar, v.codec), out, "codec parameters");
    Check(avio_open(&v.format->pb, out.c_str(), AVIO_FLAG_WRITE), out, "cannot open for writing");
    Check(avformat_write_header(v.format, nullptr), out, "cannot write the header");
    v.header_written = true;
    v.scale = sws_getContext(options.width, options.height, AV_PIX_FMT_RGB24, options.width,
                             options.height, AV_PIX_FMT_YUV420P, SWS_BILINEAR, nullptr, nullptr, nullptr);
    PBAC_CHECK(v.scale != nullptr, "sws_getContext");
  }
}

VideoWriter::~VideoWriter() {
  // A writer dropped unfinished (a run stopped mid-evaluation) still closes a playable file.
  try {
    Finish();
  } catch (const core::Error&) {
    // Destructors do not throw; a file that could not be finished is left as it is.
  }
}

namespace {

// Writes every packet the encoder has ready: into the container, or as one PNG file each.
void Drain(AVCodecContext* codec, AVPacket* packet, AVFormatContext* format, AVStream* stream,
           const fs::path& out, int64_t& png_index) {
  while (true) {
    const int r = avcodec_receive_packet(codec, packet);
    if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return;
    Check(r, out, "encoding failed");
    if (format == nullptr) {
      const fs::path file = out / fmt::format("frame_{:05d}.png", png_index++);
      std::ofstream f(file, std::ios::binary);
      f.write(reinterpret_cast<const char*>(packet->data), packet->size);
      if (!f) core::Fail(core::ErrorKind::kIo, "{}: cannot write", file.string());
    } else {
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      Check(av_interleaved_write_frame(format, packet), out, "cannot write a frame");
    }
    av_packet_unref(packet);
  }
}

}  // namespace

void VideoWriter::Add(const std::vector<uint8_t>& rgb) {
  Impl& v = *impl_;
  PBAC_CHECK(!v.finished && rgb.size() == static_cast<size_t>(options_.width) * options_.height * 3,
             "frame of {} bytes for {} x {}", rgb.size(), options_.width, options_.height);
  Check(av_frame_make_writable(v.frame), out_, "frame not writable");
  if (png_) {
    for (int y = 0; y < options_.height; ++y) {
      std::copy_n(rgb.data() + static_cast<size_t>(y) * options_.width * 3, options_.width * 3,
                  v.frame->data[0] + static_cast<size_t>(y) * v.frame->linesize[0]);
    }
  } else {
    const uint8_t* src[1] = {rgb.data()};
    const int stride[1] = {options_.width * 3};
    sws_scale(v.scale, src, stride, 0, options_.height, v.frame->data, v.frame->linesize);
  }
  v.frame->pts = frames_;
  Check(avcodec_send_frame(v.codec, v.frame), out_, "cannot encode a frame");
  int64_t index = frames_;
  Drain(v.codec, v.packet, v.format, v.stream, out_, index);
  ++frames_;
}

void VideoWriter::Finish() {
  Impl& v = *impl_;
  if (v.finished) return;
  v.finished = true;
  Check(avcodec_send_frame(v.codec, nullptr), out_, "cannot flush the encoder");
  int64_t index = frames_;
  Drain(v.codec, v.packet, v.format, v.stream, out_, index);
  if (v.header_written) Check(av_write_trailer(v.format), out_, "cannot write the trailer");
}

}  // namespace pbac::render

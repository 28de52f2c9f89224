// RGB frames to an MP4 file (H.264 through FFmpeg's libavcodec/libavformat, MPEG-4 part 2 where
// libx264 is missing) or to a folder of PNG files (FFmpeg's PNG encoder): Debian's FFmpeg
// libraries do what no hand-written encoder should.
//
//   render::VideoWriter video("episode.mp4", {.width = 640, .height = 480, .fps = 30});
//   video.Add(rgb);            // height x width x 3, top row first
//   video.Finish();            // the trailer (the destructor finishes an unfinished file too)
//
// A path ending in "/" or naming an existing folder gets frame_00000.png, frame_00001.png, ...
// Failures are core::Error(kIo) naming the file and FFmpeg's message.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

namespace pbac::render {

// The frame rate of a video of an env stepped every `seconds_per_step`: the control rate,
// rounded, in [1, 240].
int FramesPerSecond(double seconds_per_step);

struct VideoOptions {
  int width = 0, height = 0;  // even
  int fps = 30;
};

class VideoWriter {
 public:
  VideoWriter(const std::filesystem::path& out, const VideoOptions& options);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  void Add(const std::vector<uint8_t>& rgb);
  void Finish();
  int64_t frames() const { return frames_; }
  bool png() const { return png_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path out_;
  VideoOptions options_;
  bool png_ = false;
  int64_t frames_ = 0;
};

}  // namespace pbac::render

// Recording cost: lossless encodings of one 640x480 stream through OpenCV's FFmpeg backend
// (FFV1 BGR, FFV1 grey, FFVHuff, HuffYUV), raw frames with a fast compressor (PNG level 1,
// raw bytes), and the SessionWriter itself (two eyes, parallel encode), on frames rendered
// by the simulated phantom rig. Prints ms/frame (median of 3 runs), bytes/frame and whether
// the decode is pixel-exact. Run: bench_recording [frames]   (default 30)

#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>
#include <hal/sim/sim_rig.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <csignal>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace palpation;

namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Figures {
  double encode_ms = 0;
  double decode_ms = 0;
  double bytes_per_frame = 0;
  bool exact = false;
};

std::uintmax_t folder_bytes(const fs::path& dir) {
  std::uintmax_t total = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) total += e.file_size();
  return total;
}

// One stream through cv::VideoWriter / cv::VideoCapture.
Figures video_codec(const std::vector<cv::Mat>& frames, const char* fourcc, bool color, const fs::path& dir) {
  Figures f;
  std::vector<double> enc;
  const fs::path path = dir / (std::string(fourcc) + (color ? "_bgr" : "_grey") + ".mkv");
  for (int run = 0; run < 3; ++run) {
    fs::remove(path);
    cv::VideoWriter w(path.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]),
                      30.0, frames[0].size(), color);
    if (!w.isOpened()) return f;
    const double t0 = now_ms();
    for (const auto& m : frames) w.write(m);
    w.release();
    enc.push_back((now_ms() - t0) / static_cast<double>(frames.size()));
  }
  f.encode_ms = median(enc);
  f.bytes_per_frame = static_cast<double>(fs::file_size(path)) / static_cast<double>(frames.size());
  cv::VideoCapture cap(path.string(), cv::CAP_FFMPEG);
  cv::Mat img, cmp;
  f.exact = true;
  const double t0 = now_ms();
  std::size_t k = 0;
  for (; k < frames.size() && cap.read(img); ++k) {
    if (!color) cv::cvtColor(img, cmp, cv::COLOR_BGR2GRAY);
    else cmp = img;
    if (cmp.size() != frames[k].size() || cv::norm(cmp, frames[k], cv::NORM_INF) != 0.0) f.exact = false;
  }
  f.decode_ms = (now_ms() - t0) / static_cast<double>(std::max<std::size_t>(k, 1));
  if (k != frames.size()) f.exact = false;
  return f;
}

// Raw frames, each its own file: PNG (zlib level 1) or plain bytes.
Figures raw_frames(const std::vector<cv::Mat>& frames, bool png, const fs::path& dir) {
  Figures f;
  const fs::path sub = dir / (png ? "png1" : "raw");
  std::vector<double> enc;
  for (int run = 0; run < 3; ++run) {
    fs::remove_all(sub);
    fs::create_directories(sub);
    const double t0 = now_ms();
    std::vector<uchar> buf;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const fs::path p = sub / (std::to_string(k) + (png ? ".png" : ".bgr"));
      if (png) {
        cv::imencode(".png", frames[k], buf, {cv::IMWRITE_PNG_COMPRESSION, 1});
        std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
      } else {
        std::ofstream(p, std::ios::binary)
            .write(reinterpret_cast<const char*>(frames[k].data), static_cast<std::streamsize>(frames[k].total() * frames[k].elemSize()));
      }
    }
    enc.push_back((now_ms() - t0) / static_cast<double>(frames.size()));
  }
  f.encode_ms = median(enc);
  f.bytes_per_frame = static_cast<double>(folder_bytes(sub)) / static_cast<double>(frames.size());
  f.exact = true;
  if (png) {
    const double t0 = now_ms();
    for (std::size_t k = 0; k < frames.size(); ++k) {
      cv::Mat m = cv::imread((sub / (std::to_string(k) + ".png")).string(), cv::IMREAD_UNCHANGED);
      if (m.empty() || cv::norm(m, frames[k], cv::NORM_INF) != 0.0) f.exact = false;
    }
    f.decode_ms = (now_ms() - t0) / static_cast<double>(frames.size());
  }
  return f;
}

// Why sessions use closed segments: one Matroska file written by a child that is SIGKILLed
// after `written` frames; returns how many frames a reader still decodes.
int frames_readable_after_kill(const std::vector<cv::Mat>& frames, int written, const fs::path& dir) {
  const fs::path path = dir / "killed.mkv";
  fs::remove(path);
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    cv::VideoWriter w(path.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 30.0,
                      frames[0].size(), true);
    for (int k = 0; k < written; ++k) w.write(frames[static_cast<std::size_t>(k) % frames.size()]);
    char done = 1;
    if (::write(fds[1], &done, 1) != 1) _exit(1);
    for (;;) ::pause();
  }
  ::close(fds[1]);
  char done = 0;
  if (::read(fds[0], &done, 1) != 1) done = 0;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  ::close(fds[0]);
  cv::VideoCapture cap(path.string(), cv::CAP_FFMPEG);
  int n = 0;
  cv::Mat img;
  while (cap.isOpened() && cap.read(img)) ++n;
  return n;
}

void print(const char* name, const Figures& f) {
  std::printf("%-34s %9.2f %9.2f %12.0f %8s\n", name, f.encode_ms, f.decode_ms, f.bytes_per_frame,
              f.exact ? "yes" : "NO");
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::max(3, std::atoi(argv[1])) : 30;
  hal::sim::SimRigOptions ro;
  ro.seconds = n / 30.0 + 0.1;
  auto rig = hal::sim::SimRig::create(ro);
  if (!rig) {
    std::fprintf(stderr, "bench_recording: %s\n", rig.error().c_str());
    return 1;
  }
  std::vector<cv::Mat> bgr, grey, right;
  std::vector<double> render;
  for (int k = 0; k < n; ++k) {
    cv::Mat l, r;
    const double t0 = now_ms();
    (*rig)->render_eye(k, hal::SourceId::Left, l);
    render.push_back(now_ms() - t0);
    (*rig)->render_eye(k, hal::SourceId::Right, r);
    bgr.push_back(l);
    right.push_back(r);
    cv::Mat g;
    cv::cvtColor(l, g, cv::COLOR_BGR2GRAY);
    grey.push_back(g);
  }
  const fs::path dir = fs::temp_directory_path() / ("palpation_bench_recording_" + std::to_string(::getpid()));
  fs::create_directories(dir);

  std::printf("bench_recording: %d frames 640x480 of the simulated phantom (image noise sigma %.1f)\n", n,
              ro.image_noise_sigma);
  std::printf("render_eye (sim rig, one eye): %.2f ms/frame (median)\n\n", median(render));
  std::printf("%-34s %9s %9s %12s %8s\n", "one stream", "enc ms", "dec ms", "bytes/frame", "exact");
  print("FFV1 BGR (session default)", video_codec(bgr, "FFV1", true, dir));
  print("FFV1 grey", video_codec(grey, "FFV1", false, dir));
  print("FFVHuff BGR (FFVH)", video_codec(bgr, "FFVH", true, dir));
  print("FFVHuff grey (FFVH)", video_codec(grey, "FFVH", false, dir));
  print("HuffYUV BGR (HFYU)", video_codec(bgr, "HFYU", true, dir));
  print("raw BGR + PNG level 1 per frame", raw_frames(bgr, true, dir));
  print("raw BGR bytes per frame", raw_frames(bgr, false, dir));
  std::printf("\n");

  // The session writer: both eyes, FFV1 BGR, one pair per call.
  for (bool parallel : {false, true}) {
    std::vector<double> runs;
    std::uintmax_t bytes = 0;
    for (int run = 0; run < 3; ++run) {
      const fs::path sdir = dir / "session";
      fs::remove_all(sdir);
      hal::session::SessionWriterOptions wo;
      wo.metadata.video.width = 640;
      wo.metadata.video.height = 480;
      wo.parallel_encode = parallel;
      auto w = hal::session::SessionWriter::create(sdir.string(), wo);
      if (!w) {
        std::fprintf(stderr, "bench_recording: %s\n", w.error().c_str());
        return 1;
      }
      const double t0 = now_ms();
      for (int k = 0; k < n; ++k) {
        hal::StereoPair p;
        p.index = k;
        p.left = {bgr[static_cast<std::size_t>(k)], k / 30.0, k, hal::SourceId::Left};
        p.right = {right[static_cast<std::size_t>(k)], k / 30.0, k, hal::SourceId::Right};
        if (!(*w)->write_pair(p).ok()) return 1;
      }
      if (!(*w)->close().ok()) return 1;
      runs.push_back((now_ms() - t0) / n);
      bytes = folder_bytes(sdir);
    }
    std::printf("SessionWriter FFV1 BGR stereo, %s encode: %.2f ms/pair (median), %.0f bytes/pair, %.1f MB/s at 30 fps\n",
                parallel ? "parallel" : "serial", median(runs), static_cast<double>(bytes) / n,
                static_cast<double>(bytes) / n * 30.0 / 1e6);
  }
  for (int written : {10, 30, 60}) {
    std::printf("single FFV1 .mkv SIGKILLed after %d frames written: %d frames decodable\n", written,
                frames_readable_after_kill(bgr, written, dir));
  }
  fs::remove_all(dir);
  return 0;
}

// Full stereo calibration time on the real chessboard set (13 pairs, 9x6, 640x480):
// detection + subpixel refinement of 26 images, two calibrateCamera, stereoCalibrate,
// stereoRectify and the report; one and two threads.
#include <tracking/calibration.h>
#include <tracking/calibration_images.h>

#include <opencv2/core.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

using namespace palpation::tracking;

int main(int argc, char** argv) {
  const std::string dir = std::string(PALPATION_SHARED_DATA_DIR) + "/opencv_stereo_chessboard_9x6";
  const int runs = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  auto paths = pair_image_globs(dir + "/left*.jpg", dir + "/right*.jpg");
  if (!paths.ok()) {
    std::fprintf(stderr, "bench_calibration: %s\n", paths.error().c_str());
    return 1;
  }
  auto pairs = load_image_pairs(*paths);
  if (!pairs.ok()) {
    std::fprintf(stderr, "bench_calibration: %s\n", pairs.error().c_str());
    return 1;
  }
  CalibrationOptions opt;
  opt.board.cols = 9;
  opt.board.rows = 6;
  opt.board.square_size = 30.0;
  for (int threads : {1, 2}) {
    cv::setNumThreads(threads);
    std::vector<double> total, detect;
    double rms = 0;
    for (int k = 0; k < runs; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<PairDetection> det;
      for (const auto& p : *pairs) det.push_back(detect_pair(p, opt.board, opt.detection));
      const auto t1 = std::chrono::steady_clock::now();
      auto r = calibrate_stereo_from_detections(det, opt);
      const auto t2 = std::chrono::steady_clock::now();
      if (!r.ok()) {
        std::fprintf(stderr, "bench_calibration: %s\n", r.error().c_str());
        return 1;
      }
      rms = r->report.rms_stereo_px;
      detect.push_back(std::chrono::duration<double>(t1 - t0).count());
      total.push_back(std::chrono::duration<double>(t2 - t0).count());
    }
    std::sort(total.begin(), total.end());
    std::sort(detect.begin(), detect.end());
    std::printf("calibration of %zu pairs, %d thread%s: total median %.3f s (p95 %.3f s), of which detection %.3f s; "
                "stereo RMS %.3f px (n=%d)\n",
                pairs->size(), threads, threads > 1 ? "s" : "", total[total.size() / 2],
                total[std::min(total.size() - 1, total.size() * 95 / 100)], detect[detect.size() / 2], rms, runs);
  }
  return 0;
}

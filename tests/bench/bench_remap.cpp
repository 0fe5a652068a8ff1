// Rectification cost: one 640x480 stereo pair through StereoRectifier (two cv::remap calls
// with CV_16SC2 tables), grey and BGR, on one and two threads. Target: well under 2 ms.
#include <tracking/calibration.h>
#include <tracking/rectifier.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

using namespace palpation::tracking;

namespace {

StereoCalibration endoscope_like() {
  StereoCalibration c;
  c.image_size = {640, 480};
  c.K1 = (cv::Mat_<double>(3, 3) << 530, 0, 322, 0, 520, 238, 0, 0, 1);
  c.D1 = (cv::Mat_<double>(1, 5) << -0.28, 0.09, 0.0008, -0.0005, 0.0);
  c.K2 = (cv::Mat_<double>(3, 3) << 536, 0, 315, 0, 527, 245, 0, 0, 1);
  c.D2 = (cv::Mat_<double>(1, 5) << -0.26, 0.07, -0.0006, 0.0004, 0.0);
  cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.005), c.R);
  c.T = (cv::Mat_<double>(3, 1) << -5.0, 0.1, 0.05);
  compute_rectification(c, 0.0);
  return c;
}

void report(const char* what, std::vector<double>& ms) {
  std::sort(ms.begin(), ms.end());
  std::printf("%-34s median %.3f ms  p95 %.3f ms  (n=%zu)\n", what, ms[ms.size() / 2], ms[ms.size() * 95 / 100],
              ms.size());
}

}  // namespace

int main() {
  auto rect = StereoRectifier::create(endoscope_like(), {640, 480});
  if (!rect.ok()) {
    std::fprintf(stderr, "bench_remap: %s\n", rect.error().c_str());
    return 1;
  }
  cv::RNG rng(1);
  for (int threads : {1, 2}) {
    cv::setNumThreads(threads);
    for (int type : {CV_8UC1, CV_8UC3}) {
      cv::Mat l(480, 640, type), r(480, 640, type), ol, orr;
      rng.fill(l, cv::RNG::UNIFORM, 0, 255);
      rng.fill(r, cv::RNG::UNIFORM, 0, 255);
      for (int k = 0; k < 30; ++k) rect->rectify(l, r, ol, orr);  // warm-up, buffers allocated once
      std::vector<double> ms;
      for (int k = 0; k < 500; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        rect->rectify(l, r, ol, orr);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      char label[64];
      std::snprintf(label, sizeof label, "rectify pair %s, %d thread%s", type == CV_8UC1 ? "grey" : "BGR ", threads,
                    threads > 1 ? "s" : "");
      report(label, ms);
    }
  }
  return 0;
}

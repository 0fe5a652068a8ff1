// The reacquisition's half-resolution hypothesis test (docs/tracking.md, Speed): one frame's
// search window (320 x 240, the whole 640 x 480 image at half resolution once the window has
// grown) against H templates of 32 x 32 (the 64 px template halved), by cv::matchTemplate
// (TM_CCOEFF_NORMED, the code before) on 1 and 2 OpenCV threads, by NccMatcher::match (one
// window and template per call, one thread) and by NccMatcher::set_window + match_in_window
// (the window's transform once per frame). Prints the median time per frame over 200 frames,
// and the largest score difference between the shared-window and matchTemplate surfaces.
#include <tracking/ncc_matcher.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

using Steady = std::chrono::steady_clock;

cv::Mat texture(int w, int h, int seed) {
  cv::Mat m(h, w, CV_32F);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(m, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(m, m, cv::Size(7, 7), 1.5);
  return m;
}

template <class F>
double median_ms(int frames, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < frames; ++i) {
    const auto a = Steady::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(Steady::now() - a).count());
  }
  std::nth_element(t.begin(), t.begin() + static_cast<long>(t.size() / 2), t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::max(10, std::atoi(argv[1])) : 200;
  const cv::Mat window = texture(320, 240, 1);
  std::vector<cv::Mat> templates;
  for (int h = 0; h < 14; ++h) templates.push_back(texture(32, 32, 100 + h));
  std::printf("bench_hypothesis_ncc: window 320x240, template 32x32, %d frames per figure\n", frames);
  std::printf("%-11s %13s %13s %13s %13s %9s\n", "hypotheses", "match 1 thr", "match 2 thr", "NccMatcher", "shared", "ratio");
  double worst = 0.0;
  palpation::tracking::NccMatcher matcher;
  for (int h : {1, 6, 10, 14}) {
    double ms[2];
    cv::Mat surface;
    for (int threads = 1; threads <= 2; ++threads) {
      cv::setNumThreads(threads);
      ms[threads - 1] = median_ms(frames, [&] {
        for (int k = 0; k < h; ++k) {
          cv::matchTemplate(window, templates[static_cast<std::size_t>(k)], surface, cv::TM_CCOEFF_NORMED);
          double v;
          cv::Point at;
          cv::minMaxLoc(surface, nullptr, &v, nullptr, &at);
        }
      });
    }
    cv::setNumThreads(1);
    const double each = median_ms(frames, [&] {
      for (int k = 0; k < h; ++k) (void)matcher.match(window, templates[static_cast<std::size_t>(k)]);
    });
    const double shared = median_ms(frames, [&] {
      matcher.set_window(window);
      for (int k = 0; k < h; ++k) (void)matcher.match_in_window(templates[static_cast<std::size_t>(k)]);
    });
    std::printf("%-11d %10.3f ms %10.3f ms %10.3f ms %10.3f ms %8.2fx\n", h, ms[0], ms[1], each, shared, ms[1] / shared);
    matcher.set_window(window);
    for (int k = 0; k < h; ++k) {
      (void)matcher.match_in_window(templates[static_cast<std::size_t>(k)]);
      cv::matchTemplate(window, templates[static_cast<std::size_t>(k)], surface, cv::TM_CCOEFF_NORMED);
      worst = std::max(worst, cv::norm(matcher.surface(), surface, cv::NORM_INF));
    }
  }
  std::printf("ratio: matchTemplate (2 threads) / shared window\n");
  std::printf("largest |shared window - matchTemplate| over the surfaces: %.2g\n", worst);
  return 0;
}

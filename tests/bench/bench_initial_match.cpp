// Where the tool can be started: ToolTipTracker::initialize on real rectified stereo pairs with
// ground-truth disparity (Middlebury 2003 Cones, 2006 Cloth3 and Wood2, half size), clicked on
// a grid up to the image borders, beside OpenCV's SGBM and a plain intensity NCC along the row
// at the same points (issue 10). Prints, per pair and for bands by the distance to the nearest
// edge (<= 16, 17-32, 33-50 px) and the interior apart: clicks, refused (with the reasons), median |error| and the
// share under 0.5 px, and which initial match the tracker used. Not run by ctest.
//
// Thresholds are chosen on Cones (the "tuning" pair) and reported on Cloth3 and Wood2.
//
//   bench_initial_match [--step PX] [--pair cones|cloth3|wood2|all] [--verbose]
//                       [--min-template PX] [--min-intensity S] [--min-aligned S] [--max-back PX]
#include <tracking/tool_tip_tracker.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

using namespace palpation;
using namespace palpation::tracking;

namespace {

struct Pair {
  std::string name;
  cv::Mat left_bgr, right_bgr, left, right;
  cv::Mat gt_left, gt_right;  // CV_32F disparity, 0 = unknown
  bool tuning = false;
};

bool load(const std::string& name, const std::string& dir, const char* l, const char* r, const char* dl,
          const char* dr, double scale, bool tuning, Pair& p) {
  p.name = name;
  p.tuning = tuning;
  p.left_bgr = cv::imread(dir + "/" + l, cv::IMREAD_COLOR);
  p.right_bgr = cv::imread(dir + "/" + r, cv::IMREAD_COLOR);
  const cv::Mat g1 = cv::imread(dir + "/" + dl, cv::IMREAD_GRAYSCALE), g2 = cv::imread(dir + "/" + dr, cv::IMREAD_GRAYSCALE);
  if (p.left_bgr.empty() || p.right_bgr.empty() || g1.empty() || g2.empty()) {
    std::fprintf(stderr, "bench_initial_match: %s not found under %s: skipped\n", name.c_str(), dir.c_str());
    return false;
  }
  cv::cvtColor(p.left_bgr, p.left, cv::COLOR_BGR2GRAY);
  cv::cvtColor(p.right_bgr, p.right, cv::COLOR_BGR2GRAY);
  g1.convertTo(p.gt_left, CV_32F, 1.0 / scale);
  g2.convertTo(p.gt_right, CV_32F, 1.0 / scale);
  return true;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// The click has a consistent match: known left GT, the matching right pixel inside the image
// with a right GT that agrees within 1 px (not occluded in the right view).
bool has_match(const Pair& p, int x, int y, double& gt) {
  gt = p.gt_left.at<float>(y, x);
  if (!(gt > 0)) return false;
  const int xr = cvRound(x - gt);
  if (xr < 0 || xr >= p.left.cols) return false;
  const float g2 = p.gt_right.at<float>(y, xr);
  return g2 > 0 && std::abs(g2 - gt) <= 1.0;
}

// Plain intensity ZNCC of the largest square template (<= 64, even) that fits at the click,
// along the row over the disparity range, parabola on the peak: the baseline.
bool plain_ncc(const Pair& p, int x, int y, double max_d, double& d) {
  int n = 64;
  const int border = std::min({x, y, p.left.cols - 1 - x, p.left.rows - 1 - y});
  while (n > 8 && n / 2 > border) n -= 8;
  if (n / 2 > border) return false;
  const cv::Rect t(x - n / 2, y - n / 2, n, n);
  const int x0 = std::max(0, t.x - static_cast<int>(max_d)), x1 = t.x;
  if (x1 < x0) return false;
  const cv::Rect w(x0, t.y, x1 - x0 + n, n);
  cv::Mat s;
  cv::matchTemplate(p.right(w), p.left(t), s, cv::TM_CCOEFF_NORMED);
  cv::Point best;
  double hi;
  cv::minMaxLoc(s, nullptr, &hi, nullptr, &best);
  double off = 0;
  if (best.x > 0 && best.x < s.cols - 1) {
    const double a = s.at<float>(0, best.x - 1), b = s.at<float>(0, best.x), c = s.at<float>(0, best.x + 1);
    const double den = a - 2 * b + c;
    if (den < 0) off = 0.5 * (a - c) / den;
  }
  d = t.x - (w.x + best.x + off);
  return true;
}

std::string reason_of(const std::string& e) {
  if (e.find("border") != std::string::npos) return "border";
  if (e.find("no room") != std::string::npos) return "no room";
  if (e.find("texture") != std::string::npos) return "no texture";
  if (e.find("specular") != std::string::npos) return "specular";
  if (e.find("no right match") != std::string::npos) return "no right match";
  if (e.find("disparity range") != std::string::npos) return "disparity range";
  if (e.find("inconsistent") != std::string::npos) return "left-right inconsistent";
  if (e.find("leaves the image") != std::string::npos) return "leaves image";
  return "other";
}

struct Cell {
  int clicks = 0;
  int refused = 0;
  std::map<std::string, int> reasons, methods;
  std::vector<double> err, sgbm_err, ncc_err;
  int sgbm_invalid = 0;
  int wrong = 0;  // started with |error| > 2 px
};

void print_cell(const char* label, const Cell& c) {
  auto share = [](const std::vector<double>& v, double lim) {
    if (v.empty()) return std::nan("");
    return 100.0 * static_cast<double>(std::count_if(v.begin(), v.end(), [&](double e) { return e < lim; })) /
           static_cast<double>(v.size());
  };
  std::printf("  %-9s clicks %4d | tracker: refused %4d (%5.1f %%), started %4d, median |err| %.3f px, < 0.5 px %5.1f %%, "
              "> 2 px %d | SGBM: invalid %4d, median %.3f px, < 0.5 px %5.1f %% | plain NCC: median %.3f px, "
              "< 0.5 px %5.1f %%\n",
              label, c.clicks, c.refused, c.clicks ? 100.0 * c.refused / c.clicks : 0.0,
              static_cast<int>(c.err.size()), median(c.err), share(c.err, 0.5), c.wrong, c.sgbm_invalid,
              median(c.sgbm_err), share(c.sgbm_err, 0.5), median(c.ncc_err), share(c.ncc_err, 0.5));
  std::printf("            refusals:");
  for (const auto& [r, k] : c.reasons) std::printf(" %s %d;", r.c_str(), k);
  std::printf("  initial match:");
  for (const auto& [m, k] : c.methods) std::printf(" %s %d;", m.c_str(), k);
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  int step = 10;
  std::string which = "all";
  bool verbose = false;
  ToolTipTrackerOptions options;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--step") && i + 1 < argc) step = std::max(2, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--pair") && i + 1 < argc) which = argv[++i];
    else if (!std::strcmp(argv[i], "--verbose")) verbose = true;
    // Threshold sweeps (on the tuning pair): the initial-match options of ToolTipTrackerOptions.
    else if (!std::strcmp(argv[i], "--min-template") && i + 1 < argc) options.min_template_size = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--min-intensity") && i + 1 < argc) options.initial_min_intensity_score = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--min-aligned") && i + 1 < argc) options.initial_min_aligned_score = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--max-back") && i + 1 < argc) options.max_left_right_error_px = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: bench_initial_match [--step PX] [--pair cones|cloth3|wood2|all] [--verbose] [--min-template PX] [--min-intensity S] [--min-aligned S] [--max-back PX]\n");
      return 2;
    }
  }
  cv::setNumThreads(1);
  const std::string data = PALPATION_SHARED_DATA_DIR;
  std::vector<Pair> pairs;
  Pair p;
  if ((which == "all" || which == "cones") &&
      load("Cones", data + "/middlebury2003_cones", "im2.png", "im6.png", "disp2.png", "disp6.png", 4.0, true, p))
    pairs.push_back(p);
  const std::string mb = data + "/middlebury2006_halfsize_cloth3_wood2";
  if ((which == "all" || which == "cloth3") &&
      load("Cloth3", mb + "/Cloth3", "view1.png", "view5.png", "disp1.png", "disp5.png", 2.0, false, p))
    pairs.push_back(p);
  if ((which == "all" || which == "wood2") &&
      load("Wood2", mb + "/Wood2", "view1.png", "view5.png", "disp1.png", "disp5.png", 2.0, false, p))
    pairs.push_back(p);
  if (pairs.empty()) return 1;

  for (const Pair& pr : pairs) {
    RectifiedGeometry g;
    g.focal_px = 700.0;
    g.cx = g.cx_right = (pr.left.cols - 1) / 2.0;
    g.cy = (pr.left.rows - 1) / 2.0;
    g.baseline = 5.0;
    g.width = pr.left.cols;
    g.height = pr.left.rows;
    double gt_max = 0;
    cv::minMaxLoc(pr.gt_left, nullptr, &gt_max);
    // SGBM over the whole pair (HH mode, 5x5 blocks), the baseline at the same clicks.
    const int num_d = ((static_cast<int>(gt_max) + 16) / 16) * 16;
    cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(0, num_d, 5, 8 * 25, 32 * 25, 1, 0, 5, 0, 0, cv::StereoSGBM::MODE_HH);
    cv::Mat disp16;
    sgbm->compute(pr.left, pr.right, disp16);
    Cell band16, band32, band50, interior;
    for (int y = 2; y < pr.left.rows - 2; y += step)
      for (int x = 2; x < pr.left.cols - 2; x += step) {
        double gt;
        if (!has_match(pr, x, y, gt)) continue;
        const int edge = std::min({x, y, pr.left.cols - 1 - x, pr.left.rows - 1 - y});
        Cell& c = edge <= 16 ? band16 : edge <= 32 ? band32 : edge <= 50 ? band50 : interior;
        ++c.clicks;
        const short s16 = disp16.at<short>(y, x);
        if (s16 <= 0) ++c.sgbm_invalid;
        else c.sgbm_err.push_back(std::abs(s16 / 16.0 - gt));
        double dn;
        if (plain_ncc(pr, x, y, gt_max + 8, dn)) c.ncc_err.push_back(std::abs(dn - gt));
        ToolTipTracker tracker(options);
        auto r = tracker.initialize(pr.left, pr.right, cv::Point2d(x, y), g, pr.left_bgr);
        if (!r.ok()) {
          ++c.refused;
          ++c.reasons[reason_of(r.error())];
          if (verbose) std::printf("%s (%d, %d) edge %d gt %.2f: %s\n", pr.name.c_str(), x, y, edge, gt, r.error().c_str());
          continue;
        }
        const InitialMatch& m = tracker.initial_match();
        ++c.methods[std::string(to_string(m.method)) + " " + std::to_string(m.template_size) + "px"];
        const double e = std::abs(r->disparity_px - gt);
        c.err.push_back(e);
        c.wrong += e > 2.0;
        if (verbose && e > 1.0)
          std::printf("%s (%d, %d) edge %d: d %.2f gt %.2f via %s (gradient %.2f, zncc %.2f, aligned %.2f)\n",
                      pr.name.c_str(), x, y, edge, r->disparity_px, gt, to_string(m.method), m.gradient_score,
                      m.intensity_score, m.aligned_score);
      }
    std::printf("%s (%dx%d, disparity 0-%.0f px, grid %d px%s):\n", pr.name.c_str(), pr.left.cols, pr.left.rows, gt_max,
                step, pr.tuning ? ", thresholds chosen here" : ", not tuned on");
    print_cell("edge<=16", band16);
    print_cell("edge<=32", band32);
    print_cell("edge<=50", band50);
    print_cell("interior", interior);
  }
  return 0;
}

// Stiffness analysis accuracy and speed (issues 5 and 9). Prints its figures; not run by ctest.
//   bench_stiffness [seeds_per_shape=20]
//   bench_stiffness --variable SEEDS         the variable operator (issue 9): candidate features,
//                                            contrast vs true ratio, shapes (docs/stiffness.md)
//   bench_stiffness --variable-shapes SEEDS  its shape table only (BENCH_SHAPE, BENCH_PRESSES,
//                                            BENCH_SEED_BASE, BENCH_KERNEL (gaussian|thin_plate),
//                                            BENCH_KERNEL_LENGTH, BENCH_GAUSSIAN_SMOOTHING,
//                                            BENCH_TPS_SMOOTHING, BENCH_LEVEL, BENCH_SEPARATING,
//                                            BENCH_HULL_MARGIN,
//                                            BENCH_DEPTH_SPREAD select and vary it)
//   bench_stiffness --dump FILE FIRST LAST [homogeneous|low]   per-session decision statistics
//   bench_stiffness --points SHAPE PRESSES ERROR_N SEED [RATIO] every point beside the rig's truth
//   (BENCH_FEATURE, BENCH_ELASTIC_N, BENCH_ELASTIC_BAND vary the analysis of --dump / --points)
//   BENCH_STIFFNESS_DUMP=DIR: the first map of each row as DIR/map_N.png;
//   BENCH_STIFFNESS_DIAG=1: a line per session with a wrong lump count (and DIR/fail_<session>.png).
// Sources: the simulated rig (hal::sim::SimRig: phantom with oval/arbitrary/multi/no inclusion,
// HC presses along the tilted plane normal, FBG force samples at 1 kHz; tool positions = the
// rig's tool truth plus Gaussian tracker noise) and the stiffness tests' own synthetic
// generator (src/stiffness/tests/synthetic_palpation.h), which also varies point density.
#include "../../src/stiffness/tests/synthetic_palpation.h"

#include <hal/sim/sim_rig.h>
#include <pipeline/force_track_join.h>
#include <stiffness/analysis.h>
#include <stiffness/overlay.h>

#include <opencv2/imgcodecs.hpp>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <utility>

namespace st = palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;
namespace sim = palpation::hal::sim;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
// CPU time of this thread: less disturbed than wall time on a shared, overloaded machine.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}
const char* g_dump_dir = nullptr;  // BENCH_STIFFNESS_DUMP=DIR writes the first map of each row there
int g_dump_count = 0;

// A session with truth, from either source.
struct Case {
  st::PalpationLog log;
  std::vector<bool> stiff;             // per scripted press
  std::vector<cv::Point2d> contact_px; // per scripted press (to match detections)
  cv::Mat mask;
  cv::Size image;
  int lumps = 0;                       // inclusion components that at least one press landed in
  double edge_px = 0.0;                // truth K is blended across the inclusion edge over about this
  std::vector<sim::PressTruth> rig_truth;  // variable-operator rig sessions: per scripted press
  bool any_stiff() const { return std::find(stiff.begin(), stiff.end(), true) != stiff.end(); }
};

// The scripted press nearest to an image position (its contact pixel), and how far it is.
std::size_t nearest_press(const Case& c, const cv::Point2d& px, double* distance_px = nullptr) {
  std::size_t best = 0;
  double bd = HUGE_VAL;
  for (std::size_t i = 0; i < c.contact_px.size(); ++i) {
    const double d = cv::norm(c.contact_px[i] - px);
    if (d < bd) { bd = d; best = i; }
  }
  if (distance_px) *distance_px = bd;
  return best;
}

// Connected components of the inclusion mask holding at least one press: the lumps a
// palpation could find at all.
int pressed_lumps(const cv::Mat& mask, const std::vector<cv::Point2d>& px) {
  cv::Mat labels;
  const int n = cv::connectedComponents(mask > 0, labels, 8, CV_32S);
  std::vector<bool> hit(static_cast<std::size_t>(n), false);
  for (const auto& p : px) {
    const int x = cvRound(p.x), y = cvRound(p.y);
    if (x >= 0 && y >= 0 && x < labels.cols && y < labels.rows && labels.at<int>(y, x) > 0) hit[static_cast<std::size_t>(labels.at<int>(y, x))] = true;
  }
  return static_cast<int>(std::count(hit.begin(), hit.end(), true));
}

// Whether the presses resolve the lumps, from the truth and the press positions only (not the
// analysis): a press belongs to a lump if it is inside it or within edge_px outside it (there
// the blended K may feel stiff); the session is resolved when (1) no lump is only grazed (an
// edge press near it but none inside: whether it was felt is a coin toss) and (2) presses of
// different lumps always have a press of no lump between them (inside the circle on the two
// as diameter: st::soft_point_between). Unresolved sessions cannot be expected to give the
// right count with any boundary method.
bool lumps_resolved(const Case& c) {
  cv::Mat labels;
  const int n = cv::connectedComponents(c.mask > 0, labels, 8, CV_32S);
  std::vector<std::vector<int>> near(c.contact_px.size());  // lumps each press belongs to
  std::vector<bool> inside(static_cast<std::size_t>(n), false), grazed(static_cast<std::size_t>(n), false);
  for (int l = 1; l < n; ++l) {
    cv::Mat dist;
    cv::distanceTransform(labels != l, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    for (std::size_t i = 0; i < c.contact_px.size(); ++i) {
      const int x = cvRound(c.contact_px[i].x), y = cvRound(c.contact_px[i].y);
      if (x < 0 || y < 0 || x >= dist.cols || y >= dist.rows) continue;
      const float d = dist.at<float>(y, x);
      if (d == 0.0f) inside[static_cast<std::size_t>(l)] = true;
      else if (d <= c.edge_px) grazed[static_cast<std::size_t>(l)] = true;
      if (d <= c.edge_px) near[i].push_back(l);
    }
  }
  for (int l = 1; l < n; ++l)
    if (grazed[static_cast<std::size_t>(l)] && !inside[static_cast<std::size_t>(l)]) return false;
  for (std::size_t i = 0; i < near.size(); ++i)
    for (std::size_t j = i + 1; j < near.size(); ++j) {
      if (near[i].empty() || near[j].empty()) continue;
      bool other_lumps = false;
      for (int li : near[i])
        for (int lj : near[j]) other_lumps |= li != lj;
      if (!other_lumps) continue;
      bool between = false;
      for (std::size_t k = 0; k < near.size() && !between; ++k)
        between = near[k].empty() && st::soft_point_between(c.contact_px[i], c.contact_px[j], c.contact_px[k]);
      if (!between) return false;
    }
  return true;
}

// The rig's truth of a session: per press stiff and contact pixel, the inclusion mask, the
// lumps pressed and the blend band in pixels.
void add_rig_truth(const sim::SimRig& r, Case& c) {
  for (const auto& p : r.presses()) {
    c.stiff.push_back(p.stiff);
    c.contact_px.push_back(p.contact_left_px);
  }
  c.mask = r.inclusion_mask_left();
  c.image = c.mask.size();
  c.lumps = pressed_lumps(c.mask, c.contact_px);
  // The rig blends K logistically with a 0.25 mm scale: membership < 0.1 beyond 0.55 mm outside.
  std::vector<double> px_per_mm;
  const auto pr = r.presses();
  for (std::size_t i = 1; i < pr.size(); ++i) {
    const double mm = cv::norm(pr[i].contact_mm - pr[i - 1].contact_mm);
    if (mm > 1.0) px_per_mm.push_back(cv::norm(pr[i].contact_left_px - pr[i - 1].contact_left_px) / mm);
  }
  c.edge_px = 0.55 * median(px_per_mm);
}

Case from_rig(sim::TumorShape shape, unsigned seed, int presses, double stiff_k, double tracker_noise_mm) {
  sim::SimRigOptions o;
  o.tumor = shape;
  o.seed = seed;
  o.presses = presses;
  o.seconds = 3.0 + presses * 2.75;
  o.stiff_k = stiff_k;
  auto rig = sim::SimRig::create(o);
  Case c;
  if (!rig) {
    std::fprintf(stderr, "SimRig: %s\n", rig.error().c_str());
    std::exit(1);
  }
  const auto& r = **rig;
  std::mt19937 rng(seed * 7919u + 1);
  std::normal_distribution<double> g(0, tracker_noise_mm);
  for (const auto& s : r.force_samples(0.0, o.seconds)) {
    const auto tt = r.tool_truth(s.time_s);
    c.log.time_s.push_back(s.time_s);
    c.log.force_n.push_back(s.force_valid ? s.f_n : std::nan(""));
    c.log.tool_mm.emplace_back(tt.tip_mm.x + g(rng), tt.tip_mm.y + g(rng), tt.tip_mm.z + g(rng));
    c.log.image_px.push_back(tt.left_px);
  }
  add_rig_truth(r, c);
  return c;
}

// The variable operator (issue 9) on the rig: per press peak error, loading speed, lambda,
// exponent and tissue depth drawn by the rig; force noise 0.05 N; the tool position as a
// tracker gives it: at the 30 Hz frames, with Gaussian noise per axis, joined to the 1 kHz
// force by linear interpolation exactly as the live pipeline does (pipeline::ForceTrackJoiner).
// Tissues are given by their depth at the target force (soft 10 mm; stiff 6.5 mm = ratio 1.54).
struct VariableRig {
  double soft_depth_mm = 10.0;
  double stiff_depth_mm = 6.5;
  double operator_error_n = 1.0;
  double force_noise_n = 0.05;
  double tracker_noise_mm = 0.05;
};

Case from_variable_rig(sim::TumorShape shape, unsigned seed, int presses, const VariableRig& v) {
  sim::SimRigOptions o;
  o.tumor = shape;
  o.seed = seed;
  o.presses = presses;
  o.seconds = 1.0 + presses * 5.25;  // the slowest presses fit: none is compressed
  o.soft_k = o.target_force_n / std::pow(v.soft_depth_mm, o.hc_n);
  o.stiff_k = o.target_force_n / std::pow(v.stiff_depth_mm, o.hc_n);
  o.operator_error_n = v.operator_error_n;
  o.force_noise_n = v.force_noise_n;
  o.variability = sim::OperatorVariability::variable();
  if (const char* e = std::getenv("BENCH_DEPTH_SPREAD")) o.variability.depth_spread = std::atof(e);  // experiments only
  auto rig = sim::SimRig::create(o);
  if (!rig) {
    std::fprintf(stderr, "SimRig: %s\n", rig.error().c_str());
    std::exit(1);
  }
  const auto& r = **rig;
  std::mt19937 rng(seed * 7919u + 3);
  std::normal_distribution<double> g(0, v.tracker_noise_mm);
  std::vector<palpation::pipeline::TrackPoint> track;
  for (std::int64_t k = 0; k < r.frame_count(); ++k) {
    const double t = static_cast<double>(k) / o.fps;
    const auto tt = r.tool_truth(t);
    palpation::pipeline::TrackPoint p;
    p.time_s = t;
    p.mm = cv::Point3d(tt.tip_mm.x + g(rng), tt.tip_mm.y + g(rng), tt.tip_mm.z + g(rng));
    p.px = tt.left_px;
    track.push_back(p);
  }
  Case c;
  c.log = palpation::pipeline::join_force_and_track(r.force_samples(0.0, o.seconds), track, 0.2);
  c.rig_truth = r.presses();
  add_rig_truth(r, c);
  return c;
}

Case from_synthetic(syn::Shape shape, unsigned seed, int cols, int rows, double stiff_k) {
  syn::Options o;
  o.shape = shape;
  o.seed = seed;
  o.cols = cols;
  o.rows = rows;
  o.stiff_k = stiff_k;
  auto s = syn::generate(o);
  Case c;
  c.log = std::move(s.log);
  for (const auto& p : s.presses) {
    c.stiff.push_back(p.stiff);
    c.contact_px.push_back(p.contact_px);
  }
  c.mask = s.mask;
  c.image = s.mask.size();
  c.lumps = pressed_lumps(c.mask, c.contact_px);
  c.edge_px = 1.28 * o.edge_blur_px;  // Gaussian-blurred K: blend < 0.1 beyond 1.28 sigma outside
  return c;
}

struct ShapeStats {
  int sessions = 0, contrast = 0, with_stiff = 0, contrast_with_stiff = 0, lumps_right = 0, points = 0, correct = 0, unmatched = 0;
  int rejected = 0;  // presses found but not grouped (weak, truncated, no feature)
  int resolved = 0, resolved_right = 0, lumps_right_one_field = 0, resolved_right_one_field = 0;
  std::vector<double> area_ratio, area_ratio_thin_plate, dice_thin_plate, dice, dice_rect, dice_area, dice_rect_area, dice_one_field, dice_nearest, ms;
  std::vector<double> dice_true_px;  // regions on the rig's true contact pixels (diagnostic: what the contact placement costs)
};

// Thesis Algorithm 3 as published: k-means always splits; the box of the lower-mean cluster.
cv::Mat thesis_box_mask(const st::PalpationAnalysis& a, cv::Size size) {
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  if (a.grouping.clusters.centers.size() < 2) return m;
  const int stiff_cluster = st::larger_is_stiffer(a.feature) ? static_cast<int>(a.grouping.clusters.centers.size()) - 1 : 0;
  std::vector<cv::Point2d> px;
  std::vector<st::StiffnessClass> cls;
  for (const auto& p : a.points) {
    px.push_back(p.press.contact_px);
    cls.push_back(p.cluster == stiff_cluster ? st::StiffnessClass::Stiff : st::StiffnessClass::Soft);
  }
  if (auto r = st::thesis_rectangle(px, cls))
    cv::rectangle(m, cv::Point(cvRound(r->x), cvRound(r->y)), cv::Point(cvRound(r->br().x), cvRound(r->br().y)), 255, -1);
  return m;
}


// BENCH_STIFFNESS_DIAG=1: one line per multi-lump session explaining the region count.
// Truth lumps = connected components of the inclusion mask; a detected point belongs to the
// lump under its contact pixel.
bool g_diag = false;
void diagnose(const char* tag, const Case& c, const st::PalpationAnalysis& a) {
  cv::Mat labels;
  const int n = cv::connectedComponents(c.mask > 0, labels, 8, CV_32S);
  if (n - 1 < 2) return;
  auto lump_at = [&](cv::Point2d p) {
    const int x = cvRound(p.x), y = cvRound(p.y);
    return (x >= 0 && y >= 0 && x < labels.cols && y < labels.rows) ? labels.at<int>(y, x) : 0;
  };
  std::vector<int> pressed(static_cast<std::size_t>(n), 0), stiff_in(static_cast<std::size_t>(n), 0);
  for (const auto& p : c.contact_px) ++pressed[static_cast<std::size_t>(lump_at(p))];
  std::vector<int> region_of_lump_hits;
  std::string regions;
  std::vector<int> lump_regions(static_cast<std::size_t>(n), 0);
  for (const auto& r : a.regions.regions) {
    std::vector<int> lumps;
    for (const auto& p : a.points) {
      if (p.cls != st::StiffnessClass::Stiff) continue;
      if (cv::pointPolygonTest(r.polygon, cv::Point2f(p.press.contact_px), false) < 0) continue;
      const int l = lump_at(p.press.contact_px);
      if (std::find(lumps.begin(), lumps.end(), l) == lumps.end()) lumps.push_back(l);
    }
    std::sort(lumps.begin(), lumps.end());
    regions += " [";
    for (int l : lumps) { regions += std::to_string(l) + " "; if (l > 0) ++lump_regions[static_cast<std::size_t>(l)]; }
    regions += "a" + std::to_string(static_cast<int>(r.area_px)) + "]";
  }
  for (const auto& p : a.points)
    if (p.cls == st::StiffnessClass::Stiff) ++stiff_in[static_cast<std::size_t>(lump_at(p.press.contact_px))];
  std::printf("  diag %s: %zu regions, truth %d lumps, pressed %d;", tag, a.regions.regions.size(), n - 1, c.lumps);
  for (int l = 1; l < n; ++l)
    std::printf(" L%d presses %d stiff %d regions %d;", l, pressed[static_cast<std::size_t>(l)], stiff_in[static_cast<std::size_t>(l)],
                lump_regions[static_cast<std::size_t>(l)]);
  std::printf(" stiff outside %d; regions (lumps inside):%s\n", stiff_in[0], regions.c_str());
}

// Comparison boundary: each pixel of the palpated area takes the class of the nearest used press
// (the union of the stiff presses' Voronoi cells).
cv::Mat nearest_press_mask(const st::PalpationAnalysis& a) {
  cv::Mat m = cv::Mat::zeros(a.regions.palpated_mask.size(), CV_8U);
  if (!a.contrast()) return m;
  std::vector<const st::PointAnalysis*> used;
  for (const auto& p : a.points)
    if (p.used()) used.push_back(&p);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      if (!a.regions.palpated_mask.at<uchar>(y, x)) continue;
      double best = HUGE_VAL;
      bool stiff = false;
      for (const auto* p : used) {
        const double d = (p->press.contact_px.x - x) * (p->press.contact_px.x - x) + (p->press.contact_px.y - y) * (p->press.contact_px.y - y);
        if (d < best) { best = d; stiff = p->cls == st::StiffnessClass::Stiff; }
      }
      if (stiff) m.at<uchar>(y, x) = 255;
    }
  return m;
}

// Relative SD of the feature among one session's healthy points (truth-labelled); nothing with
// fewer than 3 healthy points.
void add_healthy_cv(const Case& c, const st::PalpationAnalysis& a, std::vector<double>& out) {
  std::vector<double> soft;
  for (const auto& p : a.points)
    if (p.used() && !c.stiff[nearest_press(c, p.press.contact_px)]) soft.push_back(p.feature);
  if (soft.size() < 3) return;
  double m = 0, ss = 0;
  for (double x : soft) m += x;
  m /= static_cast<double>(soft.size());
  for (double x : soft) ss += (x - m) * (x - m);
  out.push_back(std::sqrt(ss / static_cast<double>(soft.size() - 1)) / m);
}

// healthy_cv: also the feature's spread among the session's healthy points (add_healthy_cv).
void score(const Case& c, const st::AnalysisOptions& opt, ShapeStats& s, const char* tag = "",
           std::vector<double>* healthy_cv = nullptr) {
  auto prepared = st::prepare_log(c.log);
  if (!prepared) { std::fprintf(stderr, "prepare: %s\n", prepared.error().c_str()); std::exit(1); }
  const auto t0 = Clock::now();
  auto a = st::analyze_palpation(prepared->log, c.image, opt);
  s.ms.push_back(ms_since(t0));
  if (!a) { std::fprintf(stderr, "analyze: %s\n", a.error().c_str()); std::exit(1); }
  if (healthy_cv) add_healthy_cv(c, *a, *healthy_cv);
  ++s.sessions;
  s.contrast += a->contrast() ? 1 : 0;
  if (c.any_stiff()) {
    ++s.with_stiff;
    s.contrast_with_stiff += a->contrast() ? 1 : 0;
  }
  // Match each detected press to the scripted one nearest in the image.
  for (const auto& p : a->points) {
    if (!p.used()) { ++s.rejected; continue; }
    double bd = 0;
    const std::size_t best = nearest_press(c, p.press.contact_px, &bd);
    if (bd > 10.0) { ++s.unmatched; continue; }
    ++s.points;
    s.correct += ((p.cls == st::StiffnessClass::Stiff) == c.stiff[best]) ? 1 : 0;
  }
  if (cv::countNonZero(c.mask) > 0) {
    s.dice.push_back(st::dice(a->regions.stiff_mask, c.mask));
    // BENCH_SESSION_DICE=1: each session's Dice on stderr, to pool seed sets ("dice TAG VALUE").
    if (std::getenv("BENCH_SESSION_DICE")) std::fprintf(stderr, "dice %s %.5f\n", tag, s.dice.back());
    s.area_ratio.push_back(double(cv::countNonZero(a->regions.stiff_mask)) / cv::countNonZero(c.mask));
    const cv::Mat box = thesis_box_mask(*a, c.image);
    s.dice_rect.push_back(st::dice(box, c.mask));
    cv::Mat in_area = c.mask & a->regions.palpated_mask, box_area = box & a->regions.palpated_mask;
    s.dice_area.push_back(st::dice(a->regions.stiff_mask & a->regions.palpated_mask, in_area));
    s.dice_rect_area.push_back(st::dice(box_area, in_area));
  }
  const bool lumps_ok = static_cast<int>(a->regions.regions.size()) == c.lumps;
  s.lumps_right += lumps_ok ? 1 : 0;
  // The same analysis with the previous boundary (one field for all lumps), for comparison.
  st::RegionOptions one = opt.region;
  one.separate_by_soft_points = false;
  std::vector<double> values;
  std::vector<cv::Point2d> px;
  for (const auto& p : a->points) { values.push_back(p.feature); px.push_back(p.press.contact_px); }
  const auto one_field = st::estimate_regions(px, values, a->grouping, c.image, one);
  const bool one_ok = static_cast<int>(one_field.regions.size()) == c.lumps;
  s.lumps_right_one_field += one_ok ? 1 : 0;
  if (cv::countNonZero(c.mask) > 0) {
    s.dice_one_field.push_back(st::dice(one_field.stiff_mask, c.mask));
    s.dice_nearest.push_back(st::dice(nearest_press_mask(*a), c.mask));
    st::RegionOptions tp = opt.region;
    tp.kernel = st::FieldKernel::ThinPlate;
    const auto thin_plate = st::estimate_regions(px, values, a->grouping, c.image, tp);
    s.dice_thin_plate.push_back(st::dice(thin_plate.stiff_mask, c.mask));
    s.area_ratio_thin_plate.push_back(double(cv::countNonZero(thin_plate.stiff_mask)) / cv::countNonZero(c.mask));
    if (!c.rig_truth.empty()) {
      std::vector<cv::Point2d> true_px = px;
      for (auto& q : true_px) q = c.contact_px[nearest_press(c, q)];
      const auto at_truth = st::estimate_regions(true_px, values, a->grouping, c.image, opt.region);
      s.dice_true_px.push_back(st::dice(at_truth.stiff_mask, c.mask));
    }
  }
  if (lumps_resolved(c)) {
    ++s.resolved;
    s.resolved_right += lumps_ok ? 1 : 0;
    s.resolved_right_one_field += one_ok ? 1 : 0;
  }
  if (g_diag && !lumps_ok) diagnose(tag, c, *a);
  if (g_diag && !lumps_ok && g_dump_dir && *tag) {
    cv::Mat img(c.image, CV_8UC3, cv::Scalar(90, 100, 140));
    std::vector<std::vector<cv::Point>> truth;
    cv::findContours(c.mask.clone(), truth, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    st::draw_stiffness_overlay(img, st::make_stiffness_map(*a));
    cv::drawContours(img, truth, -1, cv::Scalar(0, 0, 0), 1);
    cv::imwrite(std::string(g_dump_dir) + "/fail_" + tag + ".png", img);
  }
  if (g_dump_dir && s.sessions == 1) {
    cv::Mat img(c.image, CV_8UC3, cv::Scalar(90, 100, 140));
    std::vector<std::vector<cv::Point>> truth;
    cv::findContours(c.mask.clone(), truth, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    st::OverlayOptions ov;
    ov.draw_rectangle = true;
    st::draw_stiffness_overlay(img, st::make_stiffness_map(*a), ov);
    cv::drawContours(img, truth, -1, cv::Scalar(0, 0, 0), 1);
    cv::imwrite(std::string(g_dump_dir) + "/map_" + std::to_string(g_dump_count++) + ".png", img);
  }
}

double median_or_nan(const std::vector<double>& v) { return v.empty() ? std::nan("") : median(v); }

// Distribution-free 95 % interval of the median: the order statistics of ranks
// n/2 -/+ 1.96 sqrt(n) / 2 (normal approximation of the binomial; sensible from n ~ 20).
std::pair<double, double> median_ci95(std::vector<double> v) {
  if (v.size() < 2) return {std::nan(""), std::nan("")};
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size()), h = 0.98 * std::sqrt(n);
  const auto rank = [&](double r) { return v[static_cast<std::size_t>(std::clamp(r, 1.0, n)) - 1]; };
  return {rank(std::floor(n / 2 - h)), rank(std::ceil(n / 2 + 1 + h))};
}

void print_row(const char* source, const char* shape, const ShapeStats& s) {
  std::printf("%-22s %-9s %4d  %6.1f%%  %5.1f%%  %5.3f / %5.3f   %5.3f / %5.3f   %5.1f%%  %2d %5.1f%%  %7.1f\n", source, shape,
              s.sessions, 100.0 * s.correct / std::max(s.points, 1), 100.0 * s.contrast / s.sessions, median_or_nan(s.dice),
              median_or_nan(s.dice_rect), median_or_nan(s.dice_area), median_or_nan(s.dice_rect_area),
              100.0 * s.lumps_right / s.sessions, s.resolved, 100.0 * s.resolved_right / std::max(s.resolved, 1), median(s.ms));
}

// The same sessions with the previous boundary (one field for all lumps) and with the
// nearest-press cells, for comparison.
void print_comparison_row(const char* source, const char* shape, const ShapeStats& s) {
  std::printf("%-22s %-9s   Dice lump fields %5.3f  one field %5.3f  thin plate %5.3f  nearest press %5.3f   lumps %5.1f%% / %5.1f%%  resolved %5.1f%% / %5.1f%%\n",
              source, shape, median_or_nan(s.dice), median_or_nan(s.dice_one_field), median_or_nan(s.dice_thin_plate), median_or_nan(s.dice_nearest),
              100.0 * s.lumps_right / s.sessions, 100.0 * s.lumps_right_one_field / s.sessions,
              100.0 * s.resolved_right / std::max(s.resolved, 1), 100.0 * s.resolved_right_one_field / std::max(s.resolved, 1));
}

void hc_recovery(double force_noise, double position_noise, int seeds) {
  std::vector<double> ek, en, el;
  for (int seed = 1; seed <= seeds; ++seed) {
    syn::Options o;
    o.seed = static_cast<unsigned>(seed);
    o.force_noise_n = force_noise;
    o.position_noise_mm = position_noise;
    o.pixel_noise_px = 0;
    auto s = syn::generate(o);
    auto a = st::analyze_palpation(st::prepare_log(s.log)->log, s.mask.size(), {});
    for (std::size_t i = 0; i < a->points.size() && i < s.presses.size(); ++i) {
      const auto& p = a->points[i];
      if (!p.hc.ok()) { ek.push_back(1); en.push_back(1); el.push_back(1); continue; }
      ek.push_back(std::abs(p.hc.k / s.presses[i].k - 1));
      en.push_back(std::abs(p.hc.n / s.presses[i].n - 1));
      el.push_back(std::abs(p.hc.lambda / s.presses[i].lambda - 1));
    }
  }
  auto p95 = [](std::vector<double> v) { std::sort(v.begin(), v.end()); return v[static_cast<std::size_t>(0.95 * (v.size() - 1))]; };
  std::printf("  force noise %.2f N, position noise %.2f mm (%zu fits): |dK/K| median %.2f%% p95 %.2f%%, |dn/n| median %.2f%% p95 %.2f%%, "
              "|dlambda/lambda| median %.2f%% p95 %.2f%%\n",
              force_noise, position_noise, ek.size(), 100 * median(ek), 100 * p95(ek), 100 * median(en), 100 * p95(en),
              100 * median(el), 100 * p95(el));
}

}  // namespace

// The variable operator (issue 9), every figure on seeds 1001.. (the decision's thresholds were
// looked at on seeds 1..150 with --dump; nothing here was tuned to these sessions).
void variable_operator_section(int seeds, bool shapes_only) {
  const unsigned base = 1000;
  std::printf("Variable operator (rig, 30 Hz track with 0.05 mm noise, force noise 0.05 N; per press: peak 8 +/- 1 N (or 2),\n"
              "loading 2-3 s, unloading 0.6-1 s, lambda 4-10 %% of K, n 1.2-1.6, depth at 8 N +/-10 %% of the tissue's), %d seeds\n\n", seeds);

  // 1. Candidate features: the whole analysis with each, same sessions.
  if (!shapes_only) {
    std::printf("Candidate features (30 presses, peaks +/-2 N; low contrast = oval, depth 6.5 vs 10 mm at 8 N):\n");
    std::printf("  %-14s %-22s %-22s %-10s %-9s %s\n", "feature", "healthy CV median/p90", "false contrast", "low found", "grouping", "Dice");
    VariableRig v;
    v.operator_error_n = 2.0;
    std::vector<Case> homo, low;
    const int n = std::min(seeds, 60);
    for (int seed = 1; seed <= n; ++seed) {
      homo.push_back(from_variable_rig(sim::TumorShape::None, base + static_cast<unsigned>(seed), 30, v));
      low.push_back(from_variable_rig(sim::TumorShape::Oval, base + 500 + static_cast<unsigned>(seed), 30, v));
    }
    for (auto f : {st::Feature::DepthAtTarget, st::Feature::DMax, st::Feature::HcK, st::Feature::HcDepth, st::Feature::ElasticDepth}) {
      for (bool gap : {false, true}) {
        st::AnalysisOptions opt;
        opt.feature = f;
        opt.contrast.homogeneous_cv = -1;
        opt.contrast.require_gap = gap;
        std::vector<double> healthy_cv;
        ShapeStats h, lo;
        for (const auto& c : homo) score(c, opt, h, "", &healthy_cv);
        for (const auto& c : low) score(c, opt, lo);
        auto p90 = [](std::vector<double> x) { std::sort(x.begin(), x.end()); return x[static_cast<std::size_t>(0.9 * (x.size() - 1))]; };
        char name[48];
        std::snprintf(name, sizeof name, "%s%s", st::to_string(f), gap ? "" : " (ratio only)");
        std::printf("  %-27s %5.3f / %5.3f   %3d/%-3d = %5.1f%%   %3d/%-3d  %5.1f%%   %5.3f\n", name, median(healthy_cv), p90(healthy_cv),
                    h.contrast, h.sessions, 100.0 * h.contrast / h.sessions, lo.contrast_with_stiff, lo.with_stiff,
                    100.0 * lo.correct / std::max(lo.points, 1), median_or_nan(lo.dice));
      }
    }
    std::printf("  (ratio only = the decision without the gap test: the group-mean ratio against one tissue of CV 0.08)\n\n");
  }

  // 2. ROC-style table: contrast called vs the true depth ratio (1 = homogeneous).
  if (!shapes_only) {
    std::printf("Contrast called (oval inclusion; ratio = healthy depth / inclusion depth at 8 N; 1.00 = homogeneous), %d sessions each:\n", seeds);
    std::printf("  %-6s %-9s %-9s %-9s %-9s\n", "ratio", "20 +/-1N", "20 +/-2N", "30 +/-1N", "30 +/-2N");
    for (double ratio : {1.0, 1.1, 1.2, 1.3, 1.4, 1.54, 2.0}) {
      std::printf("  %-6.2f", ratio);
      for (int presses : {20, 30})
        for (double err : {1.0, 2.0}) {
          VariableRig v;
          v.operator_error_n = err;
          v.stiff_depth_mm = v.soft_depth_mm / ratio;
          ShapeStats s;
          for (int seed = 1; seed <= seeds; ++seed)
            score(from_variable_rig(ratio == 1.0 ? sim::TumorShape::None : sim::TumorShape::Oval,
                                    base + 2000 + static_cast<unsigned>(seed), presses, v), {}, s);
          const int called = ratio == 1.0 ? s.contrast : s.contrast_with_stiff;
          const int of = ratio == 1.0 ? s.sessions : s.with_stiff;
          std::printf(" %5.1f%%   ", 100.0 * called / std::max(of, 1));
        }
      std::printf("\n");
    }
    std::printf("  (the row 1.00 is the false-contrast rate; sessions with no press inside the inclusion are left out of the others)\n\n");
  }

  // 3. Shapes: grouping, Dice, region count.
  std::printf("%-30s %-9s %4s  %7s  %6s  %-15s   %-15s   %6s  %-9s %7s\n", "source", "shape", "runs", "grouping", "contr.",
              "Dice ours/rect", "Dice in area", "lumps", "resolved", "ms");
  for (double ratio : {1.54, 2.0})
    for (int presses : {20, 30})
      for (auto shape : {sim::TumorShape::Oval, sim::TumorShape::Arbitrary, sim::TumorShape::Multi}) {
        if (const char* only = std::getenv("BENCH_SHAPE"); only && std::string(only) != sim::to_string(shape)) continue;
        if (const char* only = std::getenv("BENCH_PRESSES"); only && std::atoi(only) != presses) continue;
        VariableRig v;
        v.stiff_depth_mm = v.soft_depth_mm / ratio;
        ShapeStats s;
        for (int seed = 1; seed <= seeds; ++seed) {
          char ratio_tag[16];
          std::snprintf(ratio_tag, sizeof ratio_tag, "_r%.2f", ratio);
          const std::string tag = "var" + std::to_string(presses) + "_" + sim::to_string(shape) + ratio_tag + "_s" + std::to_string(seed);
          st::AnalysisOptions opt;
          if (const char* e = std::getenv("BENCH_TPS_SMOOTHING")) opt.region.tps_smoothing = std::atof(e);
          if (const char* e = std::getenv("BENCH_SEPARATING")) opt.region.separating_index_max = std::atof(e);
          if (const char* e = std::getenv("BENCH_LEVEL")) opt.region.level = std::atof(e);
          if (const char* e = std::getenv("BENCH_KERNEL")) opt.region.kernel = std::string(e) == "thin_plate" ? st::FieldKernel::ThinPlate : st::FieldKernel::Gaussian;
          if (const char* e = std::getenv("BENCH_KERNEL_LENGTH")) opt.region.kernel_length_spacing = std::atof(e);
          if (const char* e = std::getenv("BENCH_GAUSSIAN_SMOOTHING")) opt.region.gaussian_smoothing = std::atof(e);
          if (const char* e = std::getenv("BENCH_HULL_MARGIN")) opt.region.hull_margin_spacing = std::atof(e);
          if (const char* e = std::getenv("BENCH_RETOUCH_WINDOW")) opt.segmentation.retouch_window_s = std::atof(e);
          const unsigned seed_base = std::getenv("BENCH_SEED_BASE") ? static_cast<unsigned>(std::atoi(std::getenv("BENCH_SEED_BASE"))) : base + 4000;
          score(from_variable_rig(shape, seed_base + static_cast<unsigned>(seed), presses, v), opt, s, tag.c_str());
        }
        char src[64];
        std::snprintf(src, sizeof src, "variable %d presses, ratio %.2f", presses, ratio);
        print_row(src, sim::to_string(shape), s);
        const auto ci = median_ci95(s.dice);
        std::printf("%-30s %-9s        (Dice median 95 %% interval %5.3f-%5.3f; on the rig's true contact pixels: %5.3f; thin-plate field %5.3f; "
                    "region area / lump area %5.3f, thin plate %5.3f; presses found but not grouped %d, the rig makes none)\n", "", "",
                    ci.first, ci.second, median_or_nan(s.dice_true_px), median_or_nan(s.dice_thin_plate), median_or_nan(s.area_ratio),
                    median_or_nan(s.area_ratio_thin_plate), s.rejected);
      }
  std::printf("\n");
}

// Calibration runs: BENCH_FEATURE (default elastic_depth), BENCH_ELASTIC_N, BENCH_ELASTIC_BAND.
st::AnalysisOptions env_options() {
  st::AnalysisOptions opt;
  opt.feature = st::Feature::ElasticDepth;
  if (const char* f = std::getenv("BENCH_FEATURE")) st::parse_feature(f, opt.feature);
  if (const char* n = std::getenv("BENCH_ELASTIC_N")) opt.elastic_n = std::atof(n);
  if (const char* b = std::getenv("BENCH_ELASTIC_BAND")) opt.elastic_top_band_mm = std::atof(b);
  return opt;
}

// --dump FILE FIRST LAST: per-session statistics of the k = 2 split for the decision's
// calibration (seeds FIRST..LAST), one CSV row per session.
void dump_sessions(const char* path, int first, int last, const std::string& mode) {
  const bool homogeneous_only = mode == "homogeneous", low_only = mode == "low";
  std::FILE* f = std::fopen(path, "w");
  std::fprintf(f, "shape,depth_ratio,presses,error_n,seed,n,ratio,gap_sd,r2,n_stiff_group,truth_stiff,contrast\n");
  const sim::TumorShape shapes[] = {sim::TumorShape::None, sim::TumorShape::Oval, sim::TumorShape::Arbitrary, sim::TumorShape::Multi};
  for (int presses : {20, 30})
    for (double err : {1.0, 2.0})
      for (auto shape : shapes)
        for (double ratio : shape == sim::TumorShape::None ? std::vector<double>{1.0} : std::vector<double>{1.2, 1.3, 1.54, 2.0}) {
          if (shape != sim::TumorShape::None && (homogeneous_only || (shape != sim::TumorShape::Oval && ratio != 1.54))) continue;
          if (low_only && (shape != sim::TumorShape::Oval || ratio != 1.54)) continue;
          for (int seed = first; seed <= last; ++seed) {
            VariableRig v;
            v.operator_error_n = err;
            v.stiff_depth_mm = v.soft_depth_mm / ratio;
            const Case c = from_variable_rig(shape, static_cast<unsigned>(seed), presses, v);
            st::AnalysisOptions opt = env_options();
            auto a = st::analyze_palpation(st::prepare_log(c.log)->log, c.image, opt);
            const auto& g = a->grouping;
            double gap = 0, pooled = 0;
            int n = 0, small = 0;
            if (g.groups.size() == 2) {
              const auto& s0 = g.groups[0];
              const auto& s1 = g.groups[1];
              n = s0.size + s1.size;
              pooled = std::sqrt(((s0.size - 1) * s0.sd * s0.sd + (s1.size - 1) * s1.sd * s1.sd) / std::max(1, n - 2));
              gap = std::abs(s1.mean - s0.mean) / pooled;
              small = s0.size;
            }
            std::fprintf(f, "%s,%.3f,%d,%.0f,%d,%d,%.5f,%.4f,%.5f,%d,%d,%d\n", sim::to_string(shape), ratio, presses, err, seed, n, g.ratio,
                         gap, g.explained, small, static_cast<int>(std::count(c.stiff.begin(), c.stiff.end(), true)), a->contrast() ? 1 : 0);
          }
          std::fflush(f);
        }
  std::fclose(f);
}

// --points SHAPE PRESSES ERROR_N SEED [DEPTH_RATIO]: every point of one variable-operator session
// beside the rig's truth.
void print_points(const char* shape_name, int presses, double err, int seed, double ratio) {
  VariableRig v;
  v.operator_error_n = err;
  v.stiff_depth_mm = v.soft_depth_mm / ratio;
  const auto shape = sim::parse_tumor(shape_name);
  if (!shape) {
    std::fprintf(stderr, "--points: %s\n", shape.error().c_str());
    std::exit(2);
  }
  const Case c = from_variable_rig(*shape, static_cast<unsigned>(seed), presses, v);
  st::AnalysisOptions opt = env_options();
  auto a = st::analyze_palpation(st::prepare_log(c.log)->log, c.image, opt);
  std::printf("%s\n", a->message.c_str());
  for (const auto& w : a->warnings) std::printf("  warning: %s\n", w.c_str());
  std::printf("  #  flags        peak_n  f_top   d_max  n_fit  n_used  elastic  hc_depth  depth@T  class | d_top  | truth: peak  A_mm  n     lambda/K load_s elastic | contact px error\n");
  for (const auto& p : a->points) {
    const auto& t = c.rig_truth[nearest_press(c, p.press.contact_px)];
    std::printf("  %2d %-12s %6.2f  %6.2f  %5.2f  %5.2f  %5.2f   %6.2f   %6.2f   %6.2f  %-5s | %6.2f | %5.2f %5.2f %5.2f  %5.3f   %4.2f  %6.2f | %5.1f %5.1f\n", p.press.index, st::press_flags_to_string(p.press.flags).c_str(),
                p.press.peak_force_n, p.top_force_n, p.d_max_mm, p.hc.n, p.elastic_n, p.elastic_depth_mm, p.hc_depth_mm, p.depth_at_target_mm,
                st::to_string(p.cls), p.top_depth_mm, t.peak_force_n, t.max_indentation_mm, t.hc_n, t.hc_lambda / t.hc_k, t.load_s, t.elastic_depth_at_target_mm,
                p.press.contact_px.x - t.contact_left_px.x, p.press.contact_px.y - t.contact_left_px.y);
  }
}

int main(int argc, char** argv) {
  if (argc > 5 && std::string(argv[1]) == "--points") {
    print_points(argv[2], std::atoi(argv[3]), std::atof(argv[4]), std::atoi(argv[5]), argc > 6 ? std::atof(argv[6]) : 1.54);
    return 0;
  }
  if (argc > 4 && std::string(argv[1]) == "--dump") {
    dump_sessions(argv[2], std::atoi(argv[3]), std::atoi(argv[4]), argc > 5 ? argv[5] : "all");
    return 0;
  }
  if (argc > 2 && (std::string(argv[1]) == "--variable" || std::string(argv[1]) == "--variable-shapes")) {
    variable_operator_section(std::max(1, std::atoi(argv[2])), std::string(argv[1]) == "--variable-shapes");
    return 0;
  }
  const int seeds = argc > 1 ? std::max(1, std::atoi(argv[1])) : 20;
  g_dump_dir = std::getenv("BENCH_STIFFNESS_DUMP");
  g_diag = std::getenv("BENCH_STIFFNESS_DIAG") != nullptr;
  std::printf("bench_stiffness: %d seeds per shape\n\n", seeds);

  // 1. Thesis Table 2.1.
  {
    const std::vector<double> dmax = {4.0506, 3.7203, 4.6906, 8.3410, 7.5510, 10.614, 9.8145, 7.7777};
    const auto g = st::group_points(dmax, st::Feature::DMax);
    std::printf("Thesis Table 2.1 d_max through the grouping: ");
    for (std::size_t i = 0; i < dmax.size(); ++i) std::printf("%zu:%s ", i + 1, st::to_string(g.cls[i]));
    std::printf("\n  %s\n  (thesis: points 1-3 Region A stiff, 4-8 Region B soft)\n\n", g.message.c_str());
  }

  // 2. HC parameter recovery through the whole pipeline (segmentation, contact placement, fit).
  std::printf("Hunt-Crossley recovery (synthetic, K 0.25/0.72, n 1.5, lambda = 0.05 K, 30 presses per seed, %d seeds):\n", std::min(seeds, 10));
  hc_recovery(0.0, 0.0, std::min(seeds, 10));
  hc_recovery(0.05, 0.0, std::min(seeds, 10));
  hc_recovery(0.05, 0.03, std::min(seeds, 10));
  std::printf("\n");

  // 3. Speed: one HC fit, one 20-point analysis.
  {
    syn::Options o;
    o.cols = 5;
    o.rows = 4;
    auto s = syn::generate(o);
    auto log = st::prepare_log(s.log)->log;
    auto seg = st::segment_presses(log);
    std::vector<double> fit_ms;
    for (int r = 0; r < 5; ++r)
      for (const auto& e : seg->presses) {
        std::vector<double> d(e.depth_smooth_mm.begin(), e.depth_smooth_mm.begin() + static_cast<long>(e.peak) + 1);
        std::vector<double> v(e.velocity_mm_s.begin(), e.velocity_mm_s.begin() + static_cast<long>(e.peak) + 1);
        std::vector<double> f(e.force_n.begin(), e.force_n.begin() + static_cast<long>(e.peak) + 1);
        const auto t0 = Clock::now();
        auto fit = st::fit_hunt_crossley(d, v, f);
        fit_ms.push_back(ms_since(t0));
        if (!fit.ok()) std::printf("  (fit not converged)\n");
      }
    std::vector<double> total, segm, map;
    for (int r = 0; r < 15; ++r) {
      auto t0 = Clock::now();
      auto sg = st::segment_presses(log);
      segm.push_back(ms_since(t0));
      t0 = Clock::now();
      auto a = st::analyze_palpation(log, cv::Size(640, 480));
      total.push_back(ms_since(t0));
      cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 100, 140));
      t0 = Clock::now();
      st::draw_stiffness_overlay(img, st::make_stiffness_map(*a));
      map.push_back(ms_since(t0));
    }
    std::printf("Speed (%zu samples at 500 Hz, %zu presses of ~%.0f loading samples):\n", log.size(), seg->presses.size(),
                static_cast<double>(seg->presses[0].peak - seg->presses[0].onset));
    auto mn = [](const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); };
    std::printf("  single HC fit: median %.3f ms, min %.3f ms (%zu fits)\n", median(fit_ms), mn(fit_ms), fit_ms.size());
    std::printf("  20-point analysis (segmentation + fits + grouping test + field + regions): median %.1f ms, min %.1f ms "
                "(segmentation median %.1f ms)\n", median(total), mn(total), median(segm));
    std::printf("  overlay drawing 640x480: median %.2f ms, min %.2f ms\n", median(map), mn(map));
    std::printf("  (15 runs; the machine is shared: min is the unloaded cost, median what a busy machine gives)\n");
    // Stage costs in thread CPU time (medians of 15).
    std::vector<double> c_seg, c_fit, c_group, c_region, c_total, c_draw;
    st::AnalysisOptions ao;
    for (int r = 0; r < 15; ++r) {
      double t = thread_cpu_ms();
      auto sg = st::segment_presses(log);
      double t1 = thread_cpu_ms();
      c_seg.push_back(t1 - t);
      std::vector<double> values;
      std::vector<cv::Point2d> px;
      for (const auto& e : sg->presses) {
        auto pa = st::analyze_press(e, ao);
        values.push_back(pa.feature);
        px.push_back(pa.press.contact_px);
      }
      double t2 = thread_cpu_ms();
      c_fit.push_back(t2 - t1);
      auto g = st::group_points(values, st::Feature::DepthAtTarget);
      double t3 = thread_cpu_ms();
      c_group.push_back(t3 - t2);
      auto reg = st::estimate_regions(px, values, g, cv::Size(640, 480));
      double t4 = thread_cpu_ms();
      c_region.push_back(t4 - t3);
      c_total.push_back(t4 - t);
      auto a = st::analyze_palpation(log, cv::Size(640, 480));
      cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 100, 140));
      double t5 = thread_cpu_ms();
      st::draw_stiffness_overlay(img, st::make_stiffness_map(*a));
      c_draw.push_back(thread_cpu_ms() - t5);
    }
    std::printf("  thread CPU time, median: total %.1f ms = segmentation %.1f + per-point depths and fits %.1f + grouping "
                "with contrast test %.1f + field and regions %.1f; overlay drawing %.2f ms\n\n",
                median(c_total), median(c_seg), median(c_fit), median(c_group), median(c_region), median(c_draw));
  }

  std::printf("%-22s %-9s %4s  %7s  %6s  %-15s   %-15s   %6s  %-9s %7s\n", "source", "shape", "runs", "grouping", "contr.",
              "Dice ours/rect", "Dice in area", "lumps", "resolved", "ms");
  std::vector<std::pair<std::string, ShapeStats>> comparison;
  // 4. Simulated rig, 20 presses.
  const sim::TumorShape shapes[] = {sim::TumorShape::Oval, sim::TumorShape::Arbitrary, sim::TumorShape::Multi, sim::TumorShape::None};
  for (int presses : {20, 36}) {
    for (auto shape : shapes) {
      ShapeStats s;
      for (int seed = 1; seed <= seeds; ++seed) {
        const std::string tag = "rig" + std::to_string(presses) + "_" + sim::to_string(shape) + "_s" + std::to_string(seed);
        score(from_rig(shape, static_cast<unsigned>(seed), presses, 0.72, 0.03), {}, s, tag.c_str());
      }
      char src[64];
      std::snprintf(src, sizeof src, "SimRig %d presses", presses);
      print_row(src, sim::to_string(shape), s);
      comparison.emplace_back(std::string(src) + "|" + sim::to_string(shape), s);
    }
  }
  // 5. Synthetic generator, two densities.
  const syn::Shape sshapes[] = {syn::Shape::Oval, syn::Shape::Arbitrary, syn::Shape::Multi, syn::Shape::None};
  for (auto grid : {std::pair<int, int>{5, 4}, std::pair<int, int>{7, 6}}) {
    for (auto shape : sshapes) {
      ShapeStats s;
      for (int seed = 1; seed <= seeds; ++seed) {
        const std::string tag = "syn" + std::to_string(grid.first) + "x" + std::to_string(grid.second) + "_" + syn::to_string(shape) + "_s" + std::to_string(seed);
        score(from_synthetic(shape, static_cast<unsigned>(seed), grid.first, grid.second, 0.72), {}, s, tag.c_str());
      }
      char src[64];
      std::snprintf(src, sizeof src, "synthetic %dx%d", grid.first, grid.second);
      print_row(src, syn::to_string(shape), s);
      comparison.emplace_back(std::string(src) + "|" + syn::to_string(shape), s);
    }
  }
  std::printf("  grouping = points classified as the truth says (stiff/not stiff; no contrast = nothing stiff)\n"
              "  contr. = sessions with contrast called; lumps = sessions whose region count equals the number of inclusion\n"
              "  components that at least one press landed in\n"
              "  Dice median over sessions: ours (Gaussian-kernel field iso-contour) / thesis Algorithm 3 rectangle (plain k-means, no test);\n"
              "  'in area' = both masks clipped to the palpated area (hull of the points)\n"
              "  resolved = sessions whose presses resolve the lumps (truth and press positions only: every lump pressed\n"
              "  inside or not touched, and a press of no lump between presses of different lumps), and the right lump\n"
              "  count among them\n\n");
  std::printf("Boundary methods on the same analyses (lump fields = the regions above; one field = a single field for\n"
              "all lumps; thin plate = the lump fields with the thin-plate spline, the previous kernel; nearest press = each\n"
              "pixel takes the class of the nearest press):\n");
  for (const auto& [name, st_] : comparison) {
    const auto bar = name.find('|');
    if (st_.dice.empty()) continue;
    print_comparison_row(name.substr(0, bar).c_str(), name.substr(bar + 1).c_str(), st_);
  }
  std::printf("\n");

  // 6. Detection at a 2x stiffness ratio vs homogeneous.
  {
    ShapeStats two, two_syn, homo;
    for (int seed = 1; seed <= seeds; ++seed) {
      score(from_rig(sim::TumorShape::Oval, static_cast<unsigned>(seed) + 100, 20, 0.50, 0.03), {}, two);
      score(from_synthetic(syn::Shape::Oval, static_cast<unsigned>(seed) + 100, 5, 4, 0.50), {}, two_syn);
    }
    std::printf("Stiffness ratio 2 (K 0.25 vs 0.50), sessions with a press inside the inclusion: contrast detected in %d/%d (SimRig, 20 presses), "
                "%d/%d (synthetic 5x4); grouping %.1f%% / %.1f%%\n",
                two.contrast_with_stiff, two.with_stiff, two_syn.contrast_with_stiff, two_syn.with_stiff,
                100.0 * two.correct / std::max(two.points, 1), 100.0 * two_syn.correct / std::max(two_syn.points, 1));
    for (int seed = 1; seed <= 5 * seeds; ++seed)
      score(from_synthetic(syn::Shape::None, static_cast<unsigned>(seed) + 1000, 5, 4, 0.72), {}, homo);
    std::printf("Homogeneous (synthetic 5x4, %d seeds): no contrast in %.1f%%; the thesis rectangle would mark a tumour in 100%%\n",
                homo.sessions, 100.0 - 100.0 * homo.contrast / homo.sessions);
  }

  // 7. The other grouping features on the same kind of sessions (synthetic 5x4).
  for (auto f : {st::Feature::DMax, st::Feature::HcK}) {
    st::AnalysisOptions opt;
    opt.feature = f;
    opt.contrast.homogeneous_cv = -1;  // per-feature default
    ShapeStats homo, two, oval;
    for (int seed = 1; seed <= 5 * seeds; ++seed)
      score(from_synthetic(syn::Shape::None, static_cast<unsigned>(seed) + 1000, 5, 4, 0.72), opt, homo);
    for (int seed = 1; seed <= seeds; ++seed) {
      score(from_synthetic(syn::Shape::Oval, static_cast<unsigned>(seed) + 100, 5, 4, 0.50), opt, two);
      score(from_synthetic(syn::Shape::Oval, static_cast<unsigned>(seed), 5, 4, 0.72), opt, oval);
    }
    std::printf("Feature %-5s: homogeneous no contrast %.1f%% (%d); ratio 2 detected %d/%d; oval grouping %.1f%%, Dice %.3f\n",
                st::to_string(f), 100.0 - 100.0 * homo.contrast / homo.sessions, homo.sessions, two.contrast_with_stiff,
                two.with_stiff, 100.0 * oval.correct / std::max(oval.points, 1), median(oval.dice));
  }
  return 0;
}

// TEMPORARY: dumps offline results to compare before/after a refactor. Deleted afterwards.
#include "synthetic_palpation.h"
#include <stiffness/analysis.h>
#include <gtest/gtest.h>
#include <cstdio>
#include <cstdlib>
using namespace palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;
TEST(ZzDump, Dump) {
  const char* path = std::getenv("OLP_DUMP");
  if (!path) GTEST_SKIP();
  FILE* f = std::fopen(path, "w");
  for (auto shape : {syn::Shape::Oval, syn::Shape::Multi, syn::Shape::None, syn::Shape::Arbitrary})
    for (unsigned seed = 1; seed <= 3; ++seed)
      for (int feat = 0; feat < 3; ++feat) {
        syn::Options o; o.shape = shape; o.seed = seed; o.cols = 5; o.rows = 4;
        if (seed == 2) { o.peak_override_n = {2.5, 11.0, 5.5}; o.double_press_index = 5; }
        if (seed == 3) { o.rate_hz = 1000; o.baseline_n = 1.3; }
        auto s = syn::generate(o);
        auto p = prepare_log(s.log);
        AnalysisOptions ao; ao.feature = static_cast<Feature>(feat);
        if (feat == 2) ao.contrast.homogeneous_cv = -1;
        auto a = analyze_palpation(p->log, cv::Size(640, 480), ao);
        std::fprintf(f, "S %d %u %d %s %s %zu\n", (int)shape, seed, feat, to_string(a->status), a->message.c_str(), a->points.size());
        std::fprintf(f, "seg %.17g %.17g %.17g\n", a->segmentation.baseline_n, a->segmentation.noise_sigma_n, a->segmentation.contact_threshold_n);
        for (auto& w : a->warnings) std::fprintf(f, "W %s\n", w.c_str());
        for (auto& q : a->points)
          std::fprintf(f, "P %d %u %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d %d %zu %.17g\n", q.press.index, q.press.flags,
                       q.press.t_contact_s, q.press.t_peak_s, q.press.t_release_s, q.d_max_mm, q.depth_at_target_mm, q.hc.k, q.hc.n,
                       q.press.contact_px.x, q.press.contact_px.y, q.feature, (int)q.cls, q.cluster, q.press.time_s.size(), q.press.tare_n);
        std::fprintf(f, "G %.17g %.17g %.17g\n", a->grouping.p_value, a->grouping.ratio, a->regions.threshold_value);
        for (auto& r : a->regions.regions) std::fprintf(f, "R %.17g %d\n", r.area_px, r.supporting_points);
        if (a->rectangle) std::fprintf(f, "rect %.17g %.17g %.17g %.17g\n", a->rectangle->x, a->rectangle->y, a->rectangle->width, a->rectangle->height);
        std::fprintf(f, "sums %.17g %.17g\n", cv::sum(a->regions.stiff_mask)[0], cv::sum(a->regions.palpated_mask)[0]);
      }
  // short log and no-press log
  PalpationLog l; for (int i = 0; i < 2; ++i) { l.time_s.push_back(i); l.force_n.push_back(0); l.tool_mm.emplace_back(0,0,0); l.image_px.emplace_back(0,0);} 
  auto sg = segment_presses(l);
  std::fprintf(f, "short %.17g %.17g %s\n", sg->baseline_n, sg->contact_threshold_n, sg->warnings[0].c_str());
  std::fclose(f);
}

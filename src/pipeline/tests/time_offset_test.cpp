// estimate_time_offset on the simulated rig's physics without rendering (fast): the tool's
// true tip positions at 30 Hz with tracker-like noise, the force stream shifted by a known
// clock offset; the no-press, no-peak and bad-input results.
#include <pipeline/time_offset.h>

#include <hal/sim/sim_rig.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace palpation::pipeline {
namespace {

struct SimSeries {
  std::vector<double> time_s;
  std::vector<cv::Point3d> mm;
  TimeSeries force;
};

// noise_mm: Gaussian noise per coordinate, about the stereo tracker's depth noise on the rig.
SimSeries simulate(double offset_s, double lambda_ratio, double seconds, double noise_mm = 0.05) {
  hal::sim::SimRigOptions o;
  o.seconds = seconds;
  o.force_time_offset_s = offset_s;
  o.hc_lambda_ratio = lambda_ratio;
  auto rig = hal::sim::SimRig::create(o);
  EXPECT_TRUE(rig.ok()) << (rig.ok() ? "" : rig.error());
  SimSeries s;
  std::mt19937 gen(7);
  std::normal_distribution<double> noise(0.0, noise_mm);
  for (std::int64_t k = 0; k < (*rig)->frame_count(); ++k) {
    const double t = static_cast<double>(k) / o.fps;
    const cv::Point3d p = (*rig)->tool_truth(t).tip_mm;
    s.time_s.push_back(t);
    s.mm.emplace_back(p.x + noise(gen), p.y + noise(gen), p.z + noise(gen));
  }
  for (const auto& f : (*rig)->force_samples(0.0, (*rig)->duration_s())) {
    s.force.time_s.push_back(f.time_s);
    s.force.value.push_back(f.f_n);
  }
  return s;
}

TimeOffsetResult estimate(const SimSeries& s, const TimeOffsetOptions& o = {}) {
  return estimate_time_offset(press_depth_mm(s.time_s, s.mm, s.force, o), s.force, o);
}

TEST(TimeOffset, RecoversKnownOffsetsOnAnElasticTarget) {
  for (const double truth_s : {0.0, 0.040, -0.025}) {
    const TimeOffsetResult r = estimate(simulate(truth_s, 0.0, 10.0));
    ASSERT_TRUE(r.ok()) << r.message;
    const double error_s = r.offset_s - truth_s;
    std::printf("truth %+.4f s: estimate %+.4f s +/- %.4f s, %d presses, peak %.4f\n", truth_s, r.offset_s,
                r.uncertainty_s, r.presses_used, r.peak_ncc);
    EXPECT_LE(std::abs(error_s), 0.005) << "truth " << truth_s;
    EXPECT_LE(std::abs(error_s), r.uncertainty_s) << "truth " << truth_s;
    EXPECT_GE(r.presses_used, 3);
    EXPECT_GT(r.peak_ncc, 0.9);
  }
}

// The camera samples the depth every 33 ms; an offset anywhere within one frame interval
// (8 phases) is recovered to 0.01 frame, below the reported uncertainty's camera-phase floor.
TEST(TimeOffset, CameraPhase) {
  double worst_s = 0;
  for (int k = 0; k < 8; ++k) {
    const double truth_s = 0.010 + k * (1.0 / 30.0) / 8.0;
    const TimeOffsetResult r = estimate(simulate(truth_s, 0.0, 10.0));
    ASSERT_TRUE(r.ok()) << r.message;
    worst_s = std::max(worst_s, std::abs(r.offset_s - truth_s));
    EXPECT_LE(std::abs(r.offset_s - truth_s), r.uncertainty_s) << "truth " << truth_s;
  }
  std::printf("worst error over one frame's phases: %.5f s\n", worst_s);
  EXPECT_LE(worst_s, 0.01 / 30.0);
}

// Tissue damping (Hunt-Crossley lambda) makes the force lead the indentation: what the
// correlation sees is the clock offset plus that mechanical lead, so on the default viscous
// phantom the estimate is earlier than the clock offset (docs/acquisition.md).
TEST(TimeOffset, ViscousTissueLooksLikeAForceLead) {
  const TimeOffsetResult r = estimate(simulate(0.0, 0.05, 10.0));
  ASSERT_TRUE(r.ok()) << r.message;
  std::printf("viscous phantom, truth 0: estimate %+.4f s +/- %.4f s\n", r.offset_s, r.uncertainty_s);
  EXPECT_LT(r.offset_s, -0.005);
}

TEST(TimeOffset, NoPressesIsAResult) {
  // 1.2 s: the first press would start at 1.45 s.
  const SimSeries s = simulate(0.0, 0.0, 1.2);
  TimeSeries flat{s.time_s, std::vector<double>(s.time_s.size(), 0.0)};
  const TimeOffsetResult r = estimate_time_offset(flat, s.force);
  EXPECT_EQ(r.status, TimeOffsetStatus::not_enough_presses);
  EXPECT_EQ(r.presses_found, 0);
  EXPECT_NE(r.message.find("not enough presses"), std::string::npos) << r.message;
  EXPECT_TRUE(press_depth_mm(s.time_s, s.mm, s.force).value.empty());
}

TEST(TimeOffset, UncorrelatedDepthHasNoClearPeak) {
  SimSeries s = simulate(0.0, 0.0, 10.0);
  TimeSeries noise{s.time_s, {}};
  std::mt19937 gen(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (std::size_t i = 0; i < s.time_s.size(); ++i) noise.value.push_back(n(gen));
  const TimeOffsetResult r = estimate_time_offset(noise, s.force);
  EXPECT_EQ(r.status, TimeOffsetStatus::no_clear_peak) << r.message;
  EXPECT_FALSE(std::isfinite(r.offset_s));
}

TEST(TimeOffset, BadInputIsAResult) {
  const TimeSeries two{{0.0, 1.0}, {0.0, 1.0}};
  EXPECT_EQ(estimate_time_offset({}, two).status, TimeOffsetStatus::bad_input);
  EXPECT_EQ(estimate_time_offset(TimeSeries{{1.0, 0.0}, {0.0, 0.0}}, two).status, TimeOffsetStatus::bad_input);
  TimeOffsetOptions o;
  o.grid_step_s = 0;
  const TimeOffsetResult r = estimate_time_offset(two, two, o);
  EXPECT_EQ(r.status, TimeOffsetStatus::bad_input);
  EXPECT_NE(r.message.find("grid_step_s"), std::string::npos);
}

TEST(TimeOffset, FindsEachPressOnce) {
  const SimSeries s = simulate(0.0, 0.0, 10.0);
  hal::sim::SimRigOptions o;
  o.seconds = 10.0;
  o.hc_lambda_ratio = 0.0;
  const auto truth = (*hal::sim::SimRig::create(o))->presses();
  const auto found = find_presses(s.force);
  ASSERT_EQ(found.size(), truth.size());
  for (std::size_t i = 0; i < found.size(); ++i) {
    EXPECT_GT(found[i][0], truth[i].t_contact_s);
    EXPECT_LT(found[i][1], truth[i].t_release_s);
  }
}

}  // namespace
}  // namespace palpation::pipeline

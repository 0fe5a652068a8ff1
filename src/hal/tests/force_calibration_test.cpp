// Force calibration against a reference sensor: a simulated recording with a known matrix.
#include <hal/force_calibration.h>
#include <hal/sim/calibration_recording.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

using namespace palpation::hal;

namespace {

double max_abs(const Eigen::Matrix<double, 2, 4>& m) { return m.cwiseAbs().maxCoeff(); }

}  // namespace

TEST(ForceCalibration, RecoversTheRigMatrixRestAndClockOffset) {
  sim::CalibrationRecordingOptions o;
  o.seconds = 12;  // six presses; the held-out 3 s have two, in different directions
  o.reference_offset_s = 0.237;
  const auto rec = sim::simulate_calibration_recording(o);
  auto rep = calibrate_force(sim::fbg_recording_from_samples(rec.fbg), rec.reference);
  ASSERT_TRUE(rep) << rep.error();
  EXPECT_NEAR(rep->offset_s, 0.237, 0.002);
  // The matrix within the noise: entries are ~15 N/nm; the direction the forces do not excite
  // is fitted to noise only.
  const auto diff = rep->calibration.matrix_n_per_nm - rec.truth.matrix_n_per_nm;
  EXPECT_LT(max_abs(diff), 0.03 * max_abs(rec.truth.matrix_n_per_nm)) << rep->calibration.matrix_n_per_nm << "\nvs\n"
                                                                       << rec.truth.matrix_n_per_nm;
  // The matrix does not see the common mode: C 1 = 0.
  EXPECT_LT(std::abs(rep->calibration.matrix_n_per_nm.row(0).sum()), 1e-9);
  // Held-out errors at the noise level (FBG 0.02 N, reference 0.01 N per axis).
  EXPECT_LT(rep->fx.rmse_n, 0.05);
  EXPECT_LT(rep->fy.rmse_n, 0.05);
  EXPECT_GT(rep->fx.rmse_n, 0.005);  // not zero: there is noise
  EXPECT_LT(rep->fx.max_error_n, 0.25);
  EXPECT_GT(rep->fx.r2, 0.999);
  EXPECT_GT(rep->fy.r2, 0.999);
  EXPECT_GT(rep->test_points, 1000);
  // The fitted model applied to a fresh sample of the rig gives the true force.
  ForceSample s = rec.fbg[1000];  // t = 1 s, inside the first press
  ForceSample truth = s;
  apply_force_model(rec.truth, truth);
  apply_force_model(rep->calibration, s);
  EXPECT_NEAR(s.fx_n, truth.fx_n, 0.05);
  EXPECT_NEAR(s.fy_n, truth.fy_n, 0.05);
}

TEST(ForceCalibration, NegativeOffsetAndRefusals) {
  sim::CalibrationRecordingOptions o;
  o.seconds = 8;
  o.reference_offset_s = -0.61;
  const auto rec = sim::simulate_calibration_recording(o);
  const auto fbg = sim::fbg_recording_from_samples(rec.fbg);
  auto rep = calibrate_force(fbg, rec.reference);
  ASSERT_TRUE(rep) << rep.error();
  EXPECT_NEAR(rep->offset_s, -0.61, 0.002);

  // One axis only: refused.
  ReferenceRecording one_axis = rec.reference;
  for (auto& v : one_axis.fy_n) v = 0;
  FbgRecording along_x = fbg;  // (the FBG still sees both; the reference cannot explain it)
  auto bad = calibrate_force(along_x, one_axis);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("both axes"), std::string::npos) << bad.error();
  // Too short.
  FbgRecording tiny;
  tiny.time_s = {0, 1};
  tiny.wavelength_nm = {{1535, 1540, 1545, 1550}, {1535, 1540, 1545, 1550}};
  EXPECT_FALSE(calibrate_force(tiny, rec.reference));
  // No overlap within +/-1 s.
  ReferenceRecording late = rec.reference;
  for (auto& t : late.time_s) t += 100;
  auto none = calibrate_force(fbg, late);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().find("overlap"), std::string::npos) << none.error();
}

TEST(ForceCalibration, CsvColumnsByNameAndLostPeaks) {
  int skipped = -1;
  auto r = parse_fbg_csv("time_s,serial,wl1_nm,wl2_nm,wl3_nm,wl4_nm,fx_n,fy_n,f_n\n"
                         "0.001,1,1535.1,1540,1545,1550,,,\n"
                         "0.002,2,,1540,1545,1550,,,\n"
                         "0.003,3,1535.2,1540,1545,1550,1,2,3\n",
                         "force.csv", &skipped);
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ(r->time_s.size(), 2u);
  EXPECT_EQ(skipped, 1);
  EXPECT_DOUBLE_EQ(r->wavelength_nm[1][0], 1535.2);
  auto ref = parse_reference_csv("fy_n,time_s,fx_n\n1,0.5,2\n", "ati.csv");
  ASSERT_TRUE(ref) << ref.error();
  EXPECT_DOUBLE_EQ(ref->fx_n[0], 2);
  EXPECT_DOUBLE_EQ(ref->fy_n[0], 1);
  auto missing = parse_reference_csv("time_s,fx_n\n0,1\n", "ati.csv");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error(), "ati.csv: no column fy_n in the header line");
  auto badnum = parse_reference_csv("time_s,fx_n,fy_n\n0,1,abc\n", "ati.csv");
  ASSERT_FALSE(badnum);
  EXPECT_EQ(badnum.error(), "ati.csv line 2: bad fy_n 'abc'");
  auto back = parse_reference_csv("time_s,fx_n,fy_n\n1,1,1\n0,1,1\n", "ati.csv");
  ASSERT_FALSE(back);
  EXPECT_NE(back.error().find("line 3"), std::string::npos);
}

TEST(ForceCalibration, YamlRoundTripAndBadFiles) {
  const auto dir = std::filesystem::temp_directory_path() / ("fbg_cal_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  FbgCalibration cal;
  cal.rest_wavelength_nm = {1535.123456789, 1540.5, 1545.25, 1550.125};
  cal.matrix_n_per_nm << 1.5, -2.25, 3, 4, 5, 6, -7, 8.125;
  const std::string path = (dir / "force_calib.yaml").string();
  ASSERT_TRUE(save_fbg_calibration(path, cal));
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("rest_wavelength_nm"), std::string::npos);
  EXPECT_NE(text.find("matrix_n_per_nm"), std::string::npos);
  auto back = load_fbg_calibration(path);
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->rest_wavelength_nm, cal.rest_wavelength_nm);
  EXPECT_EQ(back->matrix_n_per_nm, cal.matrix_n_per_nm);

  const std::string bad = (dir / "bad.yaml").string();
  std::ofstream(bad) << "%YAML:1.0\n---\nrest_wavelength_nm: !!opencv-matrix\n   rows: 1\n   cols: 3\n   dt: d\n   data: [ 1, 2, 3 ]\n";
  auto r = load_fbg_calibration(bad);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("matrix_n_per_nm"), std::string::npos) << r.error();
  EXPECT_FALSE(load_fbg_calibration((dir / "none.yaml").string()));
  std::filesystem::remove_all(dir);
}

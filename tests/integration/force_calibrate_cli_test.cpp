// palpation force-calibrate on a simulated calibration recording with a known matrix: the FBG
// samples as a session's force.csv, the reference sensor on its own clock and rate.
#include "cli/commands.h"

#include <hal/force_calibration.h>
#include <hal/session/json.h>
#include <hal/session/session_format.h>
#include <hal/sim/calibration_recording.h>

#include <core/numbers.h>

#include <gtest/gtest.h>

#include <QTemporaryDir>

#include <fstream>
#include <sstream>

namespace palpation::cli {
namespace {

TEST(ForceCalibrateCli, RecoversAKnownMatrixAndWritesTheYaml) {
  QTemporaryDir dir;
  const std::string d = dir.path().toStdString();
  hal::sim::CalibrationRecordingOptions o;
  o.seconds = 12;
  o.reference_offset_s = 0.42;
  const auto rec = hal::sim::simulate_calibration_recording(o);
  {
    std::ofstream f(d + "/force.csv");
    f << hal::session::kForceCsvHeader << "\n";
    for (const auto& s : rec.fbg) f << hal::session::force_csv_row(s) << "\n";
    std::ofstream r(d + "/ati.csv");
    r << "time_s,fx_n,fy_n,fz_n\n";
    for (std::size_t j = 0; j < rec.reference.time_s.size(); ++j)
      r << numbers::format_round_trip(rec.reference.time_s[j]) << "," << numbers::format_round_trip(rec.reference.fx_n[j]) << ","
        << numbers::format_round_trip(rec.reference.fy_n[j]) << ",0\n";
  }
  std::ostringstream out, err;
  const int rc = run_force_calibrate({"--fbg", d + "/force.csv", "--reference", d + "/ati.csv", "--out", d + "/cal.yaml"}, out, err);
  ASSERT_EQ(rc, 0) << err.str();
  auto j = hal::json::parse(out.str());
  ASSERT_TRUE(j) << j.error() << "\n" << out.str();
  EXPECT_NEAR((*j)["offset_s"].get<double>(), 0.42, 0.002);
  for (const char* axis : {"fx", "fy"}) {
    EXPECT_LT((*j)[axis]["rmse_n"].get<double>(), 0.05) << out.str();
    EXPECT_LT((*j)[axis]["max_error_n"].get<double>(), 0.25) << out.str();
    EXPECT_GT((*j)[axis]["r2"].get<double>(), 0.999) << out.str();
  }
  auto cal = hal::load_fbg_calibration(d + "/cal.yaml");
  ASSERT_TRUE(cal) << cal.error();
  const double scale = rec.truth.matrix_n_per_nm.cwiseAbs().maxCoeff();
  EXPECT_LT((cal->matrix_n_per_nm - rec.truth.matrix_n_per_nm).cwiseAbs().maxCoeff(), 0.03 * scale);

  // Bad input: a one-line reason, exit 2.
  std::ostringstream out2, err2;
  EXPECT_EQ(run_force_calibrate({"--fbg", d + "/none.csv", "--reference", d + "/ati.csv", "--out", d + "/x.yaml"}, out2, err2), 2);
  EXPECT_NE(err2.str().find("cannot open"), std::string::npos) << err2.str();
  std::ofstream(d + "/bad.csv") << "time_s,fx_n\n0,1\n";
  std::ostringstream out3, err3;
  EXPECT_EQ(run_force_calibrate({"--fbg", d + "/force.csv", "--reference", d + "/bad.csv", "--out", d + "/x.yaml"}, out3, err3), 2);
  EXPECT_NE(err3.str().find("no column fy_n"), std::string::npos) << err3.str();
}

}  // namespace
}  // namespace palpation::cli

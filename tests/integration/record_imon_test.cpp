// palpation record --force imon-emulator:...,unplug=S,replug=S --force-calib: the I-MON USB
// backend (FTDI port, decoder, peak fit, force model) on the byte-level emulator, end to end
// through the recorder: force.csv holds every spectrum once (serials consecutive across the
// unplug), forces from the calibration, and the unplug is in events.csv and on stderr.
#include "cli/commands.h"
#include "file_text.h"

#include <hal/force_calibration.h>
#include <hal/session/session_format.h>

#include <gtest/gtest.h>

#include <QTemporaryDir>

#include <sstream>

namespace palpation::cli {
namespace {

TEST(RecordImon, KeepsEverySpectrumOnceAcrossAnUnplug) {
  QTemporaryDir dir;
  const std::string d = dir.path().toStdString();
  hal::FbgCalibration cal;
  cal.rest_wavelength_nm = {1530.0, 1540.0, 1550.0, 1560.0};
  cal.matrix_n_per_nm << 10, 0, -10, 0, 0, 10, 0, -10;
  ASSERT_TRUE(hal::save_fbg_calibration(d + "/calib.yaml", cal));
  std::ostringstream out, err;
  const int rc = run_record({"--force", "imon-emulator:pixels=256,unplug=0.5,replug=0.8", "--force-calib", d + "/calib.yaml",
                             "--sim-seconds", "2", "--seconds", "1.4", "--out", d + "/s"},
                            out, err);
  ASSERT_EQ(rc, 0) << err.str() << out.str();
  EXPECT_NE(err.str().find("device unplugged; waiting for it to return"), std::string::npos) << err.str();
  EXPECT_NE(test::slurp(d + "/s/events.csv").find("device unplugged"), std::string::npos);
  auto table = hal::session::parse_force_csv(test::slurp(d + "/s/force.csv"));
  ASSERT_TRUE(table) << table.error();
  const auto& rows = table->rows;
  ASSERT_GE(rows.size(), 200u) << out.str();  // 1.1 s plugged at up to 1 kHz; a loaded 2-core machine does less
  double biggest_gap_s = 0.0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].serial, rows[0].serial + i) << "row " << i;  // every spectrum once, across the unplug
    ASSERT_TRUE(rows[i].force_valid) << "row " << i;
    // The default trajectory moves each peak by at most 150 pm: |f| stays within 10 N/nm x 0.6 nm.
    ASSERT_LT(rows[i].f_n, 6.0) << "row " << i;
    if (i > 0) biggest_gap_s = std::max(biggest_gap_s, rows[i].time_s - rows[i - 1].time_s);
  }
  EXPECT_GT(biggest_gap_s, 0.2);  // the 0.3 s unplugged
}

}  // namespace
}  // namespace palpation::cli

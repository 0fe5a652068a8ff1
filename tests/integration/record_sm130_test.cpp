// palpation record --force sm130://127.0.0.1:PORT against the simulated interrogator serving
// the simulated rig's FBG samples at 1 kHz, with the rig's own calibration as --force-calib:
// force.csv keeps the whole 1 kHz stream, every sample once, across a dropped link, and its
// forces are the rig's.
#include "cli/commands.h"
#include "file_text.h"

#include <hal/force_calibration.h>
#include <hal/session/session_format.h>
#include <hal/sim/sim_rig.h>
#include <hal/sm130_sim_server.h>

#include <gtest/gtest.h>

#include <QTemporaryDir>

#include <chrono>
#include <sstream>
#include <thread>

namespace palpation::cli {
namespace {

TEST(RecordSm130, KeepsTheWholeStreamOnceAcrossADroppedLink) {
  hal::sim::SimRigOptions ro;
  ro.seconds = 4;
  auto rig = hal::sim::SimRig::create(ro);
  ASSERT_TRUE(rig) << rig.error();
  auto server = hal::Sm130SimServer::start({}, hal::fbg_source_from_rig(*rig));
  ASSERT_TRUE(server) << server.error();
  QTemporaryDir dir;
  const std::string d = dir.path().toStdString();
  ASSERT_TRUE(hal::save_fbg_calibration(d + "/rig_calib.yaml", (*rig)->fbg_calibration()));

  std::thread saboteur([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    (*server)->drop_connection();
  });
  std::ostringstream out, err;
  const int rc = run_record({"--force", "sm130://127.0.0.1:" + std::to_string((*server)->port()), "--force-calib",
                             d + "/rig_calib.yaml", "--sim-seconds", "4", "--seconds", "1.5", "--out", d + "/s"},
                            out, err);
  saboteur.join();
  ASSERT_EQ(rc, 0) << err.str() << out.str();
  EXPECT_GE((*server)->connections(), 2u);  // it reconnected
  auto table = hal::session::parse_force_csv(test::slurp(d + "/s/force.csv"));
  ASSERT_TRUE(table) << table.error();
  const auto& rows = table->rows;
  ASSERT_GE(rows.size(), 1200u) << out.str();  // ~1.5 s at 1 kHz
  int invalid = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].serial, rows[i - 1].serial + 1) << "row " << i;  // every sample once, none lost
    EXPECT_GE(rows[i].time_s, rows[i - 1].time_s);
    const auto truth = (*rig)->force_sample(rows[i].serial % 4000);
    if (!rows[i].force_valid) {
      ++invalid;
      continue;
    }
    ASSERT_NEAR(rows[i].fx_n, truth.fx_n, 1e-3) << "row " << i;  // 1e-6 nm granularity
    ASSERT_NEAR(rows[i].fy_n, truth.fy_n, 1e-3) << "row " << i;
  }
  EXPECT_EQ(invalid, 0);
}

}  // namespace
}  // namespace palpation::cli

// The live loop as a new user meets it (QTest, offscreen): the workstation on the simulated
// rig, a real left mouse click on the tool tip at the rig's truth, the track ok, several
// presses, a table row per press with the group the rig's truth says, and the right-eye frame
// carrying the map; a click where no track can start says why; right click stops tracking.
#include "gui/eye_view.h"
#include "gui/live_palpation_panel.h"
#include "gui/main_window.h"
#include "gui/right_eye_output.h"
#include "gui/tracking_panel.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <gui/frame_image.h>

#include <QAction>
#include <QtTest>

#include <cmath>

class LiveLoopTest : public QObject {
  Q_OBJECT

 private slots:
  void clickTrackPressAndSeeTheMap() {
    // 20 s: seven presses, so a late start (a loaded machine) still leaves five whole ones.
    auto options = palpation::gui::parse_workstation_options({"--seed", "1", "--sim-seconds", "20"});
    QVERIFY2(options.ok(), options.ok() ? "" : options.error().c_str());
    auto clock = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(options->devices, clock);
    QVERIFY(devices.ok());
    palpation::gui::MainWindowOptions wo;
    wo.calibration_file = std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml";
    palpation::gui::MainWindow w(std::move(*devices), clock, wo);
    w.resize(1280, 900);
    w.show();
    w.right_eye_output()->show();
    auto rig = w.sim_rig();
    QVERIFY(rig);
    auto* left = w.video_panel()->eye(palpation::hal::SourceId::Left);
    QTRY_VERIFY_WITH_TIMEOUT(!left->image().isNull(), 10000);

    // A scripted click near the border cannot start a track: the window says why.
    w.click_rectified(QPointF(3, 240), 0.0);
    QTRY_VERIFY_WITH_TIMEOUT(w.tracking_panel()->click_text().contains("border"), 5000);
    QVERIFY(w.tracking_panel()->state_text().contains("not tracking"));

    // A real mouse click on the tool tip where the rig's truth has it (the sim rig's images
    // are rectified already, so raw = rectified pixels). The tool rests for the first 0.4 s and
    // then moves about 1 px per frame: the click lands on the next pair, within a few px.
    const auto truth = rig->tool_truth(clock->now_s());
    QTest::mouseClick(left, Qt::LeftButton, {}, left->widget_pos_of(QPointF(truth.left_px.x, truth.left_px.y)).toPoint());
    QTRY_VERIFY_WITH_TIMEOUT(w.tracking_panel()->click_text().contains("tracking the tool tip"), 5000);
    QTRY_VERIFY_WITH_TIMEOUT(w.tracking_panel()->state_text().contains("tracking (ok)"), 5000);
    QVERIFY(left->tool_marker().has_value());
    QVERIFY(left->tool_marker()->tip_px.has_value());
    const auto now = rig->tool_truth(w.last_live_frame()->time_s);
    QVERIFY(std::hypot(left->tool_marker()->tip_px->x() - now.left_px.x, left->tool_marker()->tip_px->y() - now.left_px.y) < 3.0);

    // Presses every 2.7 s; each becomes a row about 0.3 s after its release.
    auto* table = w.live_palpation_panel();
    QTRY_VERIFY_WITH_TIMEOUT(table->row_count() >= 5, 30000);
    QVERIFY2(table->status_text().contains("contrast"), qPrintable(table->status_text()));
    QVERIFY(!table->status_text().contains("no contrast"));
    const auto presses = rig->presses();
    int matched = 0;
    for (int r = 0; r < table->row_count(); ++r) {
      const double u = table->cell(r, 2).toDouble(), v = table->cell(r, 3).toDouble();
      const palpation::hal::sim::PressTruth* best = nullptr;
      for (const auto& p : presses)
        if (!best || std::hypot(p.contact_left_px.x - u, p.contact_left_px.y - v) <
                         std::hypot(best->contact_left_px.x - u, best->contact_left_px.y - v))
          best = &p;
      QVERIFY(best);
      QVERIFY2(std::hypot(best->contact_left_px.x - u, best->contact_left_px.y - v) < 4.0, "row far from any press");
      ++matched;
      if (table->cell(r, 11).contains("truncated")) continue;  // a press the click came in the middle of
      QCOMPARE(table->cell(r, 10), QString(best->stiff ? "stiff" : "soft"));
    }
    QCOMPARE(matched, table->row_count());

    // The right-eye frame carries the map: every point, moved by the mean disparity, is drawn over.
    QTest::qWait(200);
    const auto frame = w.last_live_frame();
    const auto snap = table->snapshot();
    QVERIFY(frame && snap && snap->analysis);
    QVERIFY(std::isfinite(snap->mean_disparity_px));
    int inside = 0, changed = 0;
    for (const auto& p : snap->map.points) {
      const int x = static_cast<int>(std::lround(p.px.x - snap->mean_disparity_px)), y = static_cast<int>(std::lround(p.px.y));
      if (x < 0 || y < 0 || x >= frame->right_bgr.cols || y >= frame->right_bgr.rows) continue;
      ++inside;
      changed += frame->right_eye_bgr.at<cv::Vec3b>(y, x) != frame->right_bgr.at<cv::Vec3b>(y, x) ? 1 : 0;
    }
    QVERIFY(inside >= 4);
    QCOMPARE(changed, inside);
    QTRY_VERIFY_WITH_TIMEOUT(w.right_eye_output()->image() == palpation::gui::to_qimage(w.last_live_frame()->right_eye_bgr), 2000);
    // ... and so does the main window's right view (the map is switched on with the first point).
    QVERIFY(w.show_map_action()->isChecked());

    // Right click stops tracking.
    QTest::mouseClick(left, Qt::RightButton, {}, left->rect().center());
    QTRY_VERIFY_WITH_TIMEOUT(w.tracking_panel()->state_text().contains("not tracking"), 5000);
    QVERIFY(left->tool_marker().has_value());
    QVERIFY(!left->tool_marker()->tip_px.has_value());  // only the "click the tool tip" hint
    QVERIFY(left->tool_marker()->label.contains("click the tool tip"));
    const auto stats = w.live_pipeline().stats();
    std::printf("live loop (GUI): %lld pairs processed, %lld skipped, %lld ok, %lld presses\n",
                static_cast<long long>(stats.pairs_processed), static_cast<long long>(stats.pairs_skipped),
                static_cast<long long>(stats.pairs_tracked_ok), static_cast<long long>(stats.presses));
  }
};

QTEST_MAIN(LiveLoopTest)
#include "live_loop_test.moc"

// Lung-surface tracking in the workstation as a user meets it (QTest, offscreen; issue 13 item
// 6): the simulated lung, Place templates, real mouse clicks on the 16 landmarks where the
// rig's truth has them, Start; every template tracked (within a few px of its landmark), the
// pairs' strain in the table and the plot, ranks and the strain map after the first analysis,
// the templates drawn on the left view and moved onto the right-eye output; a bad pair list
// is refused with the reason; Stop stops.
#include "gui/eye_view.h"
#include "gui/main_window.h"
#include "gui/right_eye_output.h"
#include "gui/surface_panel.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <gui/frame_image.h>

#include <QAction>
#include <QLineEdit>
#include <QPushButton>
#include <QTabWidget>
#include <QtTest>

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace {

// Pixels where two images of one size differ.
int differing_pixels(const QImage& a, const QImage& b) {
  if (a.size() != b.size()) return -1;
  const QImage x = a.convertToFormat(QImage::Format_RGB888), y = b.convertToFormat(QImage::Format_RGB888);
  int n = 0;
  for (int r = 0; r < x.height(); ++r)
    for (int c = 0; c < x.width(); ++c) n += x.pixel(c, r) != y.pixel(c, r);
  return n;
}

}  // namespace

class SurfacePanelTest : public QObject {
  Q_OBJECT

 private slots:
  void clickTemplatesTrackThemAndSeeTheStrain() {
    auto options = palpation::gui::parse_workstation_options({"--scenario", "lung", "--seed", "1", "--sim-seconds", "30"});
    QVERIFY2(options.ok(), options.ok() ? "" : options.error().c_str());
    auto clock = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(options->devices, clock);
    QVERIFY(devices.ok());
    palpation::gui::MainWindowOptions wo;
    wo.calibration_file = std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml";
    palpation::gui::MainWindow w(std::move(*devices), clock, wo);
    w.resize(1280, 1000);
    w.show();
    w.right_eye_output()->show();
    auto rig = w.sim_rig();
    QVERIFY(rig);
    auto* panel = w.surface_panel();
    auto* left = w.video_panel()->eye(palpation::hal::SourceId::Left);
    QTRY_VERIFY_WITH_TIMEOUT(w.last_live_frame() && w.last_live_frame()->rectified, 10000);
    QVERIFY(!panel->start_button()->isEnabled());  // nothing placed yet
    auto* tabs = w.findChild<QTabWidget*>();
    QVERIFY(tabs);
    tabs->setCurrentWidget(panel);  // the user opens the Surface tab
    QVERIFY(panel->isVisible());

    // Place templates: the views switch to the rectified pixels the tracker sees.
    QTest::mouseClick(panel->place_button(), Qt::LeftButton);
    QVERIFY(panel->wants_clicks());
    QVERIFY(w.rectify_action()->isChecked());
    QTRY_VERIFY_WITH_TIMEOUT(w.last_live_frame()->rectified, 2000);
    const auto truth = rig->landmarks(clock->now_s());
    for (const auto& l : truth)
      QTest::mouseClick(left, Qt::LeftButton, {}, left->widget_pos_of(QPointF(l.left_px.x, l.left_px.y)).toPoint());
    QCOMPARE(static_cast<int>(panel->pending_clicks().size()), 16);
    // A click lands in image pixels where it was aimed: within a widget pixel's worth of image
    // pixels, plus the surface's motion between the frame on screen and the truth's time.
    const double image_px_per_widget_px = 1.0 / (left->widget_pos_of(QPointF(100, 0)).x() - left->widget_pos_of(QPointF(0, 0)).x()) * 100.0;
    for (std::size_t i = 0; i < truth.size(); ++i)
      QVERIFY2(std::hypot(panel->pending_clicks()[i].x - truth[i].left_px.x, panel->pending_clicks()[i].y - truth[i].left_px.y) <
                   2.0 * image_px_per_widget_px + 1.0,
               qPrintable(QStringLiteral("click %1 at (%2, %3), landmark at (%4, %5)").arg(i)
                              .arg(panel->pending_clicks()[i].x).arg(panel->pending_clicks()[i].y)
                              .arg(truth[i].left_px.x).arg(truth[i].left_px.y)));
    const std::vector<cv::Point2d> clicks = panel->pending_clicks();

    // A pair of a template with itself: refused, the reason shown.
    panel->pairs_edit()->setText("0-1,3-3");
    QTest::mouseClick(panel->start_button(), Qt::LeftButton);
    QVERIFY2(panel->message_text().contains("itself"), qPrintable(panel->message_text()));
    QVERIFY(!w.surface_snapshot() || !w.surface_snapshot()->tracking);

    // The 4 x 4 landmark grid's rows and columns.
    QStringList pairs;
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i) {
        if (i < 3) pairs << QStringLiteral("%1-%2").arg(4 * j + i).arg(4 * j + i + 1);
        if (j < 3) pairs << QStringLiteral("%1-%2").arg(4 * j + i).arg(4 * (j + 1) + i);
      }
    panel->pairs_edit()->setText(pairs.join(","));
    QTest::mouseClick(panel->start_button(), Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(panel->message_text().contains("tracking 16 templates"), 5000);
    QVERIFY(!panel->wants_clicks());
    QVERIFY(!left->tool_marker() || left->tool_marker()->label.isEmpty());  // no "click the tool tip" hint over the templates
    QTRY_VERIFY_WITH_TIMEOUT(w.surface_snapshot() && w.surface_snapshot()->tracking, 5000);

    // Tracked: each template follows its landmark from where it was placed (the click) on the
    // frame Start took: the rig's truth motion since that frame, within a pixel.
    QTRY_VERIFY_WITH_TIMEOUT(w.surface_snapshot()->frame >= 90, 15000);
    auto snap = w.surface_snapshot();
    QVERIFY2(panel->state_text().contains("16 templates: 16 ok"), qPrintable(panel->state_text()));
    const auto at_start = rig->landmarks(snap->started_time_s), now = rig->landmarks(snap->time_s);
    double worst = 0;
    for (std::size_t i = 0; i < now.size(); ++i) {
      const cv::Point2d expected = clicks[i] + (now[i].left_px - at_start[i].left_px);
      worst = std::max(worst, cv::norm(snap->samples[i].position_px - expected));
    }
    QVERIFY2(worst < 1.0, qPrintable(QStringLiteral("a template is %1 px off its landmark's motion").arg(worst)));

    // The pairs' strain in the table and on the plot; ranked, and a map, after the analysis.
    QCOMPARE(panel->pair_row_count(), 24);
    QTRY_VERIFY_WITH_TIMEOUT(panel->pair_cell(0, 3) == "1", 5000);
    QVERIFY(panel->pair_cell(0, 1) != "--");
    QVERIFY(panel->strain_plot()->point_count() > 100);
    QVERIFY(snap->map.has_value() || w.surface_snapshot()->map.has_value());
    QVERIFY2(panel->stiff_region_text().startsWith("palpate here first") || panel->stiff_region_text().startsWith("strain map:"),
             qPrintable(panel->stiff_region_text()));

    // Drawn: the left view is the live frame plus the templates and windows; the right-eye
    // output is the pipeline's composed frame plus the moved overlay.
    QTRY_VERIFY_WITH_TIMEOUT(w.last_live_frame()->time_s >= snap->time_s, 2000);
    QTest::qWait(100);
    auto frame = w.last_live_frame();
    QVERIFY(std::isfinite(w.surface_snapshot()->disparity_px));
    const QImage raw_left = palpation::gui::to_qimage(frame->left_bgr);
    QCOMPARE(left->image().size(), raw_left.size());
    QVERIFY(differing_pixels(left->image(), raw_left) > 500);
    const QImage composed = palpation::gui::to_qimage(frame->right_eye_bgr);
    QVERIFY(w.right_eye_output()->isVisible());
    QCOMPARE(w.right_eye_output()->image().size(), composed.size());
    QVERIFY(differing_pixels(w.right_eye_output()->image(), composed) > 500);

    // Stop.
    QTest::mouseClick(panel->stop_button(), Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(!w.surface_snapshot()->tracking, 5000);
    QVERIFY(panel->state_text().contains("stopped"));
    // The left view is the tool's again: its "click the tool tip" hint comes back.
    QTRY_VERIFY_WITH_TIMEOUT(left->tool_marker() && left->tool_marker()->label.contains("click the tool tip"), 5000);
  }
};

QTEST_MAIN(SurfacePanelTest)
#include "surface_panel_test.moc"

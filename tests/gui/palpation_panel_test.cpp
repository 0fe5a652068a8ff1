// The palpation panel and the overlays, offscreen: a 12 s simulated phantom session is
// analysed off the GUI thread exactly as `palpation analyze --session`; the right-eye output
// then shows the stiffness map moved to the right frame and "force: --" while no current
// force exists; a bad folder is a one-line error and no map. The raw/rectified toggle is on
// with the sim rig's calibration and off (with a status-bar reason) for a wrong image size.
#include "cli/commands.h"
#include "gui/force_panel.h"
#include "gui/frame_image.h"
#include "gui/main_window.h"
#include "gui/palpation_panel.h"
#include "gui/right_eye_output.h"
#include "gui/eye_view.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <tracking/calibration_io.h>

#include <QAction>
#include <QFile>
#include <pipeline/right_eye_composer.h>

#include <QSignalSpy>
#include <QStatusBar>
#include <QTemporaryDir>
#include <QtTest>

#include <clocale>
#include <cmath>
#include <locale>
#include <sstream>

namespace {

std::unique_ptr<palpation::gui::MainWindow> make_window(palpation::gui::MainWindowOptions wo,
                                                        std::shared_ptr<const palpation::Clock> clock) {
  auto options = palpation::gui::parse_workstation_options({"--sim-seconds", "3", "--seed", "7"});
  if (!options) return nullptr;
  auto devices = palpation::acquisition::make_rig_devices(options->devices, clock);
  if (!devices) return nullptr;
  return std::make_unique<palpation::gui::MainWindow>(std::move(*devices), clock, wo);
}

}  // namespace

class PalpationPanelTest : public QObject {
  Q_OBJECT

 private slots:
  void initTestCase() {
    QVERIFY(tmp_.isValid());
    session_ = tmp_.filePath("phantom");
    std::ostringstream out, err;
    const int rc = palpation::cli::run_simulate(
        {"--scenario", "phantom", "--seed", "3", "--seconds", "12", "--out", session_.toStdString()}, out, err);
    QVERIFY2(rc == 0, err.str().c_str());
    clock_ = std::make_shared<palpation::MonotonicClock>();
    palpation::gui::MainWindowOptions wo;
    wo.autostart = false;  // no live force: the cue must say "force: --"
    window_ = make_window(wo, clock_);
    QVERIFY(window_);
  }

  void cleanupTestCase() { window_.reset(); }

  void analysesASessionOffTheGuiThread() {
    auto* panel = window_->palpation_panel();
    QSignalSpy done(panel, &palpation::gui::PalpationPanel::analysisFinished);
    panel->analyzeSession(session_);
    QVERIFY(panel->busy() || done.count() == 1);
    QTRY_VERIFY_WITH_TIMEOUT(done.count() == 1, 90000);
    QCOMPARE(done.at(0).at(0).toBool(), true);
    const auto& o = panel->last_outcome();
    QVERIFY(o.has_value());
    QVERIFY2(o->error.empty(), o->error.c_str());
    QVERIFY(o->points > 0);
    QVERIFY(panel->result_text().startsWith(QString::number(o->points) + " points"));
    QVERIFY(panel->result_text().contains("contrast: "));
    QVERIFY(panel->has_map());
    QVERIFY(!panel->published_map()->left.points.empty());
    // The simulated track has a disparity: a rectified pair, the phantom in front of the rig.
    QVERIFY(std::isfinite(panel->published_map()->mean_disparity_px));
    QVERIFY(panel->published_map()->mean_disparity_px > 1.0);
    // ... and it is the simulator's true disparity at the presses' contacts (mean over the
    // rows where in_contact turns on; presses differ by several px, so 2 px is a real bound).
    QFile truth(session_ + "/truth_tool.csv");
    QVERIFY(truth.open(QIODevice::ReadOnly));
    const QStringList header = QString(truth.readLine()).trimmed().split(',');
    const int c_contact = header.indexOf("in_contact"), c_disp = header.indexOf("disparity_px");
    QVERIFY(c_contact >= 0 && c_disp >= 0);
    double sum = 0;
    int n = 0;
    bool was_in = false;
    while (!truth.atEnd()) {
      const QStringList f = QString(truth.readLine()).trimmed().split(',');
      if (f.size() <= std::max(c_contact, c_disp)) continue;
      const bool in = f[c_contact] == "1";
      if (in && !was_in) {
        sum += f[c_disp].toDouble();
        ++n;
      }
      was_in = in;
    }
    QVERIFY(n > 0);
    QVERIFY2(std::abs(panel->published_map()->mean_disparity_px - sum / n) < 2.0,
             qPrintable(QString("%1 vs truth %2").arg(panel->published_map()->mean_disparity_px).arg(sum / n)));
  }

  // The workstation analyses the same session to the same numbers under a decimal-comma
  // locale (issue 12: under de_DE.UTF-8 it used to refuse frames.csv): the C library's
  // (de_DE.UTF-8 where installed) and a ',' C++ global locale, as a German desktop gives.
  void analysisIsTheSameUnderADecimalCommaLocale() {
    auto* panel = window_->palpation_panel();
    QVERIFY(panel->last_outcome().has_value());
    const palpation::gui::PalpationOutcome c = *panel->last_outcome();
    const cv::Mat c_index = c.map.stiffness_index.clone();
    struct CommaNumpunct : std::numpunct<char> {
      char do_decimal_point() const override { return ','; }
      char do_thousands_sep() const override { return '.'; }
      std::string do_grouping() const override { return "\3"; }
    };
    const std::string c_before = std::setlocale(LC_ALL, nullptr);
    const std::locale cpp_before;
    for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8"})
      if (std::setlocale(LC_ALL, name)) break;
    std::locale::global(std::locale(std::locale::classic(), new CommaNumpunct));
    QSignalSpy done(panel, &palpation::gui::PalpationPanel::analysisFinished);
    panel->analyzeSession(session_);
    const bool finished = QTest::qWaitFor([&] { return done.count() == 1; }, 90000);
    std::locale::global(cpp_before);
    std::setlocale(LC_ALL, c_before.c_str());
    QVERIFY(finished);
    const auto& o = panel->last_outcome();
    QVERIFY(o.has_value());
    QVERIFY2(o->error.empty(), o->error.c_str());
    QCOMPARE(o->points, c.points);
    QCOMPARE(o->grouped, c.grouped);
    QCOMPARE(o->contrast, c.contrast);
    QCOMPARE(o->regions, c.regions);
    QCOMPARE(o->summary, c.summary);
    QVERIFY(o->mean_disparity_px == c.mean_disparity_px ||
            (std::isnan(o->mean_disparity_px) && std::isnan(c.mean_disparity_px)));
    QCOMPARE(o->map.points.size(), c.map.points.size());
    for (std::size_t i = 0; i < c.map.points.size(); ++i) {
      QCOMPARE(o->map.points[i].px.x, c.map.points[i].px.x);
      QCOMPARE(o->map.points[i].px.y, c.map.points[i].px.y);
      QCOMPARE(static_cast<int>(o->map.points[i].cls), static_cast<int>(c.map.points[i].cls));
    }
    QCOMPARE(o->map.legend_title, c.map.legend_title);  // "... at 8.0 N", not "8,0"
    QCOMPARE(o->map.stiffness_index.size(), c_index.size());
    if (!c_index.empty()) QCOMPARE(cv::norm(o->map.stiffness_index, c_index, cv::NORM_INF), 0.0);
  }

  // Captures a few pairs and returns the last frame the live pipeline composed for the right
  // eye (the right-eye output shown, so it paints it).
  void capture_a_few_frames(std::shared_ptr<const palpation::pipeline::LiveFrame>& out) {
    window_->right_eye_output()->show();
    window_->session().start_capturing();
    QTest::qWait(100);
    const auto started = window_->display_stats().frames_shown;
    QTRY_VERIFY2_WITH_TIMEOUT(window_->display_stats().frames_shown > started + 5, "no live frames", 10000);
    window_->session().stop_capturing();
    QTest::qWait(300);  // the queued frames are shown
    out = window_->last_live_frame();
  }

  void rightEyeShowsTheMovedOverlayAndNoStaleForce() {
    auto* panel = window_->palpation_panel();
    QVERIFY(panel->has_map());
    const auto& map = *panel->published_map();
    const cv::Mat index_before = map.left.stiffness_index.clone();
    std::shared_ptr<const palpation::pipeline::LiveFrame> frame;
    capture_a_few_frames(frame);
    QVERIFY(frame);
    // Drawing never alters the published map (warp_stiffness_map writes into shared buffers).
    QVERIFY(index_before.empty() || cv::norm(index_before, map.left.stiffness_index, cv::NORM_INF) == 0.0);
    const cv::Mat& raw = frame->right_bgr;
    const cv::Mat& shown = frame->right_eye_bgr;
    QCOMPARE(shown.size(), raw.size());
    QVERIFY(cv::norm(shown, raw, cv::NORM_INF) > 0);
    // Every palpated point of the analysed session, moved left by the mean disparity, is drawn over.
    const double d = map.mean_disparity_px;
    int changed_at_points = 0, inside = 0;
    for (const auto& p : map.left.points) {
      const int x = static_cast<int>(std::lround(p.px.x - d)), y = static_cast<int>(std::lround(p.px.y));
      if (x < 0 || y < 0 || x >= raw.cols || y >= raw.rows) continue;
      ++inside;
      changed_at_points += shown.at<cv::Vec3b>(y, x) != raw.at<cv::Vec3b>(y, x) ? 1 : 0;
    }
    QVERIFY(inside > 0);
    QCOMPARE(changed_at_points, inside);
    // Exactly the composer's drawing of that map, the frame's tool and its force (a valid
    // sample while capturing, within 0.3 s of the pair).
    QVERIFY(frame->force.has_value());
    QVERIFY(frame->time_s - frame->force->time_s <= 0.3);
    palpation::pipeline::RightEyeComposer composer;
    composer.set_map(map.left, d, 1);
    palpation::pipeline::RightEyeCueOptions cue;
    cue.target_n = window_->force_panel()->target_n();
    cv::Mat expected = raw.clone();
    composer.draw(expected, frame->tool, frame->force, cue, frame->rectified);
    QCOMPARE(cv::norm(expected, shown, cv::NORM_INF), 0.0);
    cv::Mat no_force = raw.clone();
    composer.draw(no_force, frame->tool, std::nullopt, cue, frame->rectified);
    QVERIFY(cv::norm(no_force, shown, cv::NORM_INF) > 0);  // the cue shows the number, not "--"
    // The right-eye window shows that very frame.
    QVERIFY(window_->right_eye_output()->image() == palpation::gui::to_qimage(shown));
  }

  void rightViewShowsTheMapWhenToggled() {
    auto* panel = window_->palpation_panel();
    QVERIFY(panel->has_map());
    auto* view = window_->video_panel()->eye(palpation::hal::SourceId::Right);
    window_->session().start_capturing();
    QTRY_VERIFY_WITH_TIMEOUT(window_->video_panel()->pairs_shown() > 2, 10000);
    window_->session().stop_capturing();
    QTest::qWait(600);  // queued pairs are shown, then the picture stays; the force goes stale (0.3 s)
    const QImage raw = view->image();
    QVERIFY(!raw.isNull());
    window_->show_map_action()->setChecked(true);  // redraws the last pair with the map
    const QImage with_map = view->image();
    const double d = panel->published_map()->mean_disparity_px;
    int inside = 0, changed = 0;
    for (const auto& p : panel->published_map()->left.points) {
      const int x = static_cast<int>(std::lround(p.px.x - d)), y = static_cast<int>(std::lround(p.px.y));
      if (x < 0 || y < 0 || x >= raw.width() || y >= raw.height()) continue;
      ++inside;
      changed += with_map.pixel(x, y) != raw.pixel(x, y) ? 1 : 0;
    }
    QVERIFY(inside > 0);
    QCOMPARE(changed, inside);
    window_->show_map_action()->setChecked(false);
    QVERIFY(view->image() == raw);
  }

  void badFolderIsAOneLineErrorAndNoMap() {
    auto* panel = window_->palpation_panel();
    QSignalSpy done(panel, &palpation::gui::PalpationPanel::analysisFinished);
    panel->analyzeSession(tmp_.filePath("no-such-session"));
    QTRY_VERIFY_WITH_TIMEOUT(done.count() == 1, 20000);
    QCOMPARE(done.at(0).at(0).toBool(), false);
    QVERIFY(!panel->has_map());
    QVERIFY(panel->result_text().contains("not a folder"));
    QVERIFY(!panel->result_text().contains('\n'));
    // Without a map the right eye shows the frame with only the force cue.
    std::shared_ptr<const palpation::pipeline::LiveFrame> frame;
    capture_a_few_frames(frame);
    QVERIFY(frame);
    palpation::pipeline::RightEyeComposer composer;
    palpation::pipeline::RightEyeCueOptions cue;
    cue.target_n = window_->force_panel()->target_n();
    cv::Mat expected = frame->right_bgr.clone();
    composer.draw(expected, frame->tool, frame->force, cue, frame->rectified);
    QCOMPARE(cv::norm(expected, frame->right_eye_bgr, cv::NORM_INF), 0.0);
  }

  void rectifyToggleFollowsTheCalibration() {
    const std::string sim_calib = std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml";
    {
      palpation::gui::MainWindowOptions wo;
      wo.calibration_file = sim_calib;
      auto w = make_window(wo, clock_);
      QVERIFY(w);
      QTRY_VERIFY_WITH_TIMEOUT(w->video_panel()->pairs_shown() > 0, 10000);
      QTRY_VERIFY_WITH_TIMEOUT(w->rectify_action()->isEnabled(), 2000);
      QVERIFY(w->calibration_error().isEmpty());
      w->rectify_action()->setChecked(true);
      const long long before = w->video_panel()->pairs_shown();
      QTRY_VERIFY_WITH_TIMEOUT(w->video_panel()->pairs_shown() > before + 2, 5000);
    }
    auto calib = palpation::tracking::load_calibration(sim_calib);
    QVERIFY2(calib, calib ? "" : calib.error().c_str());
    calib->image_size = cv::Size(800, 600);
    const std::string wrong = tmp_.filePath("wrong_size.yaml").toStdString();
    auto saved = palpation::tracking::save_calibration(wrong, *calib);
    QVERIFY2(saved, saved ? "" : saved.error().c_str());
    palpation::gui::MainWindowOptions wo;
    wo.calibration_file = wrong;
    auto w = make_window(wo, clock_);
    QVERIFY(w);
    QTRY_VERIFY_WITH_TIMEOUT(w->video_panel()->pairs_shown() > 0, 10000);
    QTRY_VERIFY_WITH_TIMEOUT(!w->calibration_error().isEmpty(), 2000);
    QVERIFY(!w->rectify_action()->isEnabled());
    const QString msg = w->statusBar()->currentMessage();
    QVERIFY2(msg.contains("800") && msg.contains("640"), qPrintable(msg));
    QVERIFY(!msg.contains('\n'));
  }

 private:
  QTemporaryDir tmp_;
  QString session_;
  std::shared_ptr<const palpation::Clock> clock_;
  std::unique_ptr<palpation::gui::MainWindow> window_;
};

QTEST_MAIN(PalpationPanelTest)
#include "palpation_panel_test.moc"

// Record and replay in the workstation, offscreen: Record / Stop recording writes a session
// (with the clicked template as an annotation) that File > Open session... replays; the
// timeline steps, seeks and plays it through the views and the live pipeline.
#include "cli/commands.h"
#include "gui/main_window.h"
#include "gui/record_panel.h"
#include "gui/replay_panel.h"
#include "gui/eye_view.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <hal/session/session_reader.h>

#include <QComboBox>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QSpinBox>
#include <QtTest>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;

class RecordReplayTest : public QObject {
  Q_OBJECT

 private slots:
  void initTestCase() {
    root_ = fs::temp_directory_path() / ("palpation_record_replay_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    auto options = palpation::gui::parse_workstation_options(
        {"--sim-seconds", "3", "--seed", "1", "--no-autostart", "--record-dir", root_.string()});
    QVERIFY2(options, options ? "" : options.error().c_str());
    clock_ = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(options->devices, clock_);
    QVERIFY2(devices, devices ? "" : devices.error().c_str());
    palpation::gui::MainWindowOptions wo;
    wo.autostart = false;
    wo.selection = options->devices;
    wo.record_folder = options->record_folder;
    wo.calibration_file = options->calibration_file;
    window_ = std::make_unique<palpation::gui::MainWindow>(std::move(*devices), clock_, wo);
    window_->resize(1100, 800);
    window_->show();
    QVERIFY(QTest::qWaitForWindowExposed(window_.get()));
  }

  void cleanupTestCase() {
    window_.reset();
    fs::remove_all(root_);
  }

  void recordWritesASessionWithItsAnnotations() {
    auto* rec = window_->record_panel();
    rec->name_edit()->setText("take1");
    rec->notes_edit()->setText("phantom 3, Rüdiger's needle driver, 0,5 mm/s");
    QTest::mouseClick(rec->record_button(), Qt::LeftButton);
    QVERIFY2(rec->recording(), qPrintable(rec->status_label()->text()));
    QVERIFY(window_->session().is_capturing());
    QCOMPARE(rec->indicator()->text(), QString::fromUtf8("\u25CF REC"));
    QTRY_VERIFY_WITH_TIMEOUT(rec->recorder()->stats().pairs_written >= 10, 8000);
    window_->click_rectified(QPointF(250, 220), -1e300);
    QTRY_VERIFY_WITH_TIMEOUT(rec->recorder()->stats().pairs_written >= 30, 8000);
    QTRY_VERIFY_WITH_TIMEOUT(rec->status_label()->text().contains("pairs"), 2000);
    QTest::mouseClick(rec->record_button(), Qt::LeftButton);
    QVERIFY(!rec->recording());
    QVERIFY(rec->indicator()->text().isEmpty());
    QVERIFY2(rec->status_label()->text().startsWith("saved"), qPrintable(rec->status_label()->text()));
    auto s = palpation::hal::session::SessionReader::open((root_ / "take1").string());
    QVERIFY2(s, s ? "" : s.error().c_str());
    QVERIFY(!(*s)->truncated());
    QVERIFY((*s)->frames().size() >= 30);
    QCOMPARE((*s)->metadata().video.codec, std::string("HFYU"));
    QCOMPARE((*s)->metadata().name, std::string("take1"));
    // From the devices (read before they moved into the capture session).
    QCOMPARE((*s)->metadata().left_camera, std::string("sim"));
    QVERIFY(std::abs((*s)->metadata().fps - 1.0 / 0.030) < 1e-6);
    QCOMPARE((*s)->metadata().force_rate_hz, 1000.0);
    QCOMPARE(QString::fromStdString((*s)->metadata().notes), QString("phantom 3, Rüdiger's needle driver, 0,5 mm/s"));
    QCOMPARE((*s)->metadata().templates.size(), std::size_t(1));
    QCOMPARE((*s)->metadata().templates[0].x_px, 250.0);
    QVERIFY(!(*s)->calibration_path().empty());
    window_->session().stop_capturing();
  }

  void openSessionStepsSeeksAndPlays() {
    std::ostringstream out, err;
    const std::string dir = (root_ / "sim").string();
    QCOMPARE(palpation::cli::run_main({"simulate", "--scenario", "phantom", "--seconds", "2", "--out", dir}, out, err), 0);
    QVERIFY2(window_->open_session(QString::fromStdString(dir)), "open_session failed");
    auto* replay = window_->replay_panel();
    auto* player = window_->player();
    QVERIFY(player);
    QVERIFY(replay->isEnabled());
    QVERIFY(!window_->session().is_capturing());
    // Paused on the first frame, shown in the views.
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(0), 5000);
    QTRY_VERIFY_WITH_TIMEOUT(replay->time_label()->text().contains("frame 0 / 59"), 3000);
    auto* left = window_->video_panel()->eye(palpation::hal::SourceId::Left);
    QTRY_VERIFY_WITH_TIMEOUT(left->feed_state() == palpation::gui::FeedState::Paused, 3000);
    QCOMPARE(left->marker_text(), QString("PAUSED"));
    // Step forward twice, back once.
    QTest::mouseClick(replay->step_forward_button(), Qt::LeftButton);
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(1), 3000);
    QTest::mouseClick(replay->step_forward_button(), Qt::LeftButton);
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(2), 3000);
    QTest::mouseClick(replay->step_back_button(), Qt::LeftButton);
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(1), 3000);
    // Seek by frame number: the next frame delivered is it (paused: delivered by a step).
    replay->frame_box()->setValue(40);
    QTest::mouseClick(replay->step_forward_button(), Qt::LeftButton);
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(40), 3000);
    QTRY_VERIFY_WITH_TIMEOUT(replay->time_label()->text().contains("frame 40 / 59"), 3000);
    // Play to the end as fast as possible; the pipeline sees the pairs.
    const auto received_before = window_->live_pipeline().stats().pairs_received;
    replay->speed_box()->setCurrentIndex(replay->speed_box()->count() - 1);
    QTest::mouseClick(replay->play_button(), Qt::LeftButton);
    QTRY_COMPARE_WITH_TIMEOUT(player->position(), qint64(59), 10000);
    QTRY_VERIFY_WITH_TIMEOUT(window_->live_pipeline().stats().pairs_received >= received_before + 19, 3000);
    QTRY_COMPARE_WITH_TIMEOUT(replay->play_button()->text(), QString("Play"), 3000);
    // Starting a capture ends the replay.
    window_->session().start_capturing();
    QTRY_VERIFY_WITH_TIMEOUT(window_->player() == nullptr, 3000);
    QVERIFY(!replay->isEnabled());
    window_->session().stop_capturing();
  }

  void openingSomethingElseIsAOneLineError() {
    const Status s = window_->open_session(QString::fromStdString((root_ / "no_such").string()));
    QVERIFY(!s);
    QVERIFY(s.error().find('\n') == std::string::npos);
  }

 private:
  using Status = palpation::Status;
  fs::path root_;
  std::shared_ptr<palpation::MonotonicClock> clock_;
  std::unique_ptr<palpation::gui::MainWindow> window_;
};

QTEST_MAIN(RecordReplayTest)
#include "record_replay_test.moc"

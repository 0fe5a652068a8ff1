// The workstation window on a shortened simulated rig, offscreen: it opens, shows real
// frames, Start/Stop change the state, the force value is a number while capturing and
// "--" when not, and a feed that stops is marked STALE rather than shown frozen.
#include "gui/control_bar.h"
#include "gui/eye_view.h"
#include "gui/force_panel.h"
#include "gui/main_window.h"
#include "gui/right_eye_output.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <QLabel>
#include <QPushButton>
#include <QRegularExpression>
#include <QtTest>

#include <cmath>

using palpation::acquisition::CaptureThread;
using palpation::acquisition::ThreadState;
using palpation::hal::SourceId;

namespace {

// Standard deviation of the grey levels: a rendered phantom has texture, a blank image none.
double grey_stddev(const QImage& image) {
  const QImage g = image.convertToFormat(QImage::Format_Grayscale8);
  double sum = 0, sum2 = 0;
  const double n = static_cast<double>(g.width()) * g.height();
  for (int y = 0; y < g.height(); ++y) {
    const uchar* row = g.constScanLine(y);
    for (int x = 0; x < g.width(); ++x) {
      sum += row[x];
      sum2 += static_cast<double>(row[x]) * row[x];
    }
  }
  const double mean = sum / n;
  return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
}

bool all_threads_in(palpation::acquisition::CaptureSession& s, ThreadState st) {
  return s.state(CaptureThread::Left) == st && s.state(CaptureThread::Right) == st && s.state(CaptureThread::Force) == st;
}

}  // namespace

class MainWindowTest : public QObject {
  Q_OBJECT

 private slots:
  void initTestCase() {
    auto options = palpation::gui::parse_workstation_options({"--sim-seconds", "3", "--seed", "7"});
    QVERIFY2(options, options ? "" : options.error().c_str());
    clock_ = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(options->devices, clock_);
    QVERIFY2(devices, devices ? "" : devices.error().c_str());
    window_ = std::make_unique<palpation::gui::MainWindow>(std::move(*devices), clock_);
    window_->resize(1100, 760);
    window_->show();
    QVERIFY(QTest::qWaitForWindowExposed(window_.get()));
  }

  void cleanupTestCase() { window_.reset(); }

  void showsASimulatedFrame() {
    auto* video = window_->video_panel();
    QTRY_VERIFY_WITH_TIMEOUT(video->pairs_shown() > 0, 5000);
    for (SourceId eye : {SourceId::Left, SourceId::Right}) {
      const QImage& img = video->eye(eye)->image();
      QVERIFY(!img.isNull());
      QCOMPARE(img.width(), 640);
      QCOMPARE(img.height(), 480);
      QVERIFY2(grey_stddev(img) > 5.0, "the frame is blank");
    }
    QTRY_VERIFY_WITH_TIMEOUT(video->eye(SourceId::Left)->feed_state() == palpation::gui::FeedState::Live, 2000);
    QVERIFY(video->eye(SourceId::Left)->marker_text().isEmpty());
  }

  void forceValueIsANumberWhileCapturing() {
    const QRegularExpression number("^\\d+\\.\\d\\d N$");
    QTRY_VERIFY_WITH_TIMEOUT(number.match(window_->force_panel()->value_text()).hasMatch(), 5000);
  }

  void stopAndStartChangeState() {
    auto* bar = window_->control_bar();
    auto& session = window_->session();
    QTRY_VERIFY_WITH_TIMEOUT(session.is_capturing() && !bar->start_button()->isEnabled(), 2000);
    QVERIFY(bar->stop_button()->isEnabled());

    QTest::mouseClick(bar->stop_button(), Qt::LeftButton);
    QVERIFY(!session.is_capturing());
    QTRY_VERIFY_WITH_TIMEOUT(bar->start_button()->isEnabled(), 1000);
    QVERIFY(!bar->stop_button()->isEnabled());
    QVERIFY(all_threads_in(session, ThreadState::Terminated));
    QTRY_VERIFY_WITH_TIMEOUT(bar->state_label(CaptureThread::Left)->text().contains("terminated"), 1000);
    // No more frames after Stop, and the views say so.
    QTest::qWait(200);  // pairs queued before the stop are delivered
    const auto shown = window_->video_panel()->pairs_shown();
    QTest::qWait(600);
    QCOMPARE(window_->video_panel()->pairs_shown(), shown);
    QTRY_COMPARE_WITH_TIMEOUT(window_->video_panel()->eye(SourceId::Right)->marker_text(), QString("STOPPED"), 1000);
    QTRY_COMPARE_WITH_TIMEOUT(window_->force_panel()->value_text(), QString("--"), 1000);

    QTest::mouseClick(bar->start_button(), Qt::LeftButton);
    QVERIFY(session.is_capturing());
    QTRY_VERIFY_WITH_TIMEOUT(!bar->start_button()->isEnabled() && bar->stop_button()->isEnabled(), 1000);
    QTRY_VERIFY_WITH_TIMEOUT(session.state(CaptureThread::Left) != ThreadState::Terminated &&
                                 session.state(CaptureThread::Left) != ThreadState::Initialised,
                             2000);
    QTRY_VERIFY_WITH_TIMEOUT(window_->video_panel()->pairs_shown() > shown, 5000);
  }

  void aFeedThatStopsIsMarkedStale() {
    // A panel of its own on a manual clock: frames stop arriving while capturing.
    auto clock = std::make_shared<palpation::ManualClock>(100.0);
    palpation::gui::VideoPanel panel(clock);
    panel.set_capturing(true);
    QCOMPARE(panel.eye(SourceId::Left)->marker_text(), QString("NO SIGNAL"));
    palpation::hal::StereoPair pair;
    pair.left.image = cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 120, 200));
    pair.right.image = pair.left.image.clone();
    panel.show_pair(pair);
    QCOMPARE(panel.eye(SourceId::Right)->feed_state(), palpation::gui::FeedState::Live);
    clock->advance_s(0.2);
    QTest::qWait(250);
    QCOMPARE(panel.eye(SourceId::Right)->feed_state(), palpation::gui::FeedState::Live);  // 0.2 s: still current
    clock->advance_s(0.6);
    QTRY_COMPARE_WITH_TIMEOUT(panel.eye(SourceId::Right)->feed_state(), palpation::gui::FeedState::Stale, 1000);
    QVERIFY(panel.eye(SourceId::Left)->marker_text().startsWith("STALE 0.8"));
    panel.show_pair(pair);
    QCOMPARE(panel.eye(SourceId::Left)->feed_state(), palpation::gui::FeedState::Live);
  }

  void rightEyeOutputShowsFrameAndForce() {
    palpation::gui::RightEyeOutput out;
    auto bad = out.show_on_screen(99);
    QVERIFY(!bad);
    QVERIFY2(QString::fromStdString(bad.error()).contains("no such screen"), bad.error().c_str());
    QVERIFY(out.show_on_screen(0));
    QVERIFY(out.isFullScreen() || out.isVisible());
    QVERIFY(out.windowFlags() & Qt::FramelessWindowHint);
    palpation::hal::StereoPair pair;
    pair.right.image = cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 120, 200));
    int processed = 0;
    out.set_frame_processor([&processed](cv::Mat& right, const palpation::hal::StereoPair&) {
      ++processed;
      right.setTo(cv::Scalar(0, 0, 255));  // an overlay step draws on the copy
    });
    out.show_pair(pair);
    QCOMPARE(processed, 1);
    QVERIFY(!out.image().isNull());
    QCOMPARE(out.image().pixelColor(5, 5), QColor(255, 0, 0));
    QCOMPARE(pair.right.image.at<cv::Vec3b>(5, 5), cv::Vec3b(10, 120, 200));  // the captured frame is untouched
    palpation::hal::ForceSample f;
    f.f_n = 7.5;
    f.force_valid = true;
    out.set_force(f, 8.0);
    QCOMPARE(palpation::gui::force_text(f), QString("7.50 N"));
    f.force_valid = false;
    QCOMPARE(palpation::gui::force_text(f), QString("--"));
    QCOMPARE(palpation::gui::force_text(std::nullopt), QString("--"));
  }

  void badOptionsAreOneLineErrors() {
    auto r = palpation::gui::parse_workstation_options({"--scenario", "moon"});
    QVERIFY(!r);
    QVERIFY2(QString::fromStdString(r.error()).contains("--scenario"), r.error().c_str());
    r = palpation::gui::parse_workstation_options({"--seed", "-3"});
    QVERIFY(!r);
    r = palpation::gui::parse_workstation_options({"--frobnicate"});
    QVERIFY(!r);
    auto unknown = palpation::gui::parse_workstation_options({"--camera-left", "webcam"});
    QVERIFY(unknown);  // syntax is fine; the device factory refuses the name
    auto devices = palpation::acquisition::make_rig_devices(unknown->devices, clock_);
    QVERIFY(!devices);
    QVERIFY2(QString::fromStdString(devices.error()).contains("unknown device"), devices.error().c_str());
    // A V4L2 path is built; a missing one fails when its thread opens it (a status line, not an exit).
    auto v4l2 = palpation::gui::parse_workstation_options({"--camera-left", "/dev/video-palpation-missing"});
    QVERIFY(v4l2);
    auto built = palpation::acquisition::make_rig_devices(v4l2->devices, clock_);
    QVERIFY2(built, built ? "" : built.error().c_str());
    const auto open = built->devices.left->open();
    QVERIFY(!open);
    QVERIFY2(QString::fromStdString(open.error()).contains("no such device"), open.error().c_str());
  }

 private:
  std::shared_ptr<palpation::MonotonicClock> clock_;
  std::unique_ptr<palpation::gui::MainWindow> window_;
};

QTEST_MAIN(MainWindowTest)
#include "main_window_test.moc"

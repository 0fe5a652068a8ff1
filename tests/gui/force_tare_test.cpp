// The workstation's Tare button, offscreen, on the I-MON emulator with a calibration that reads a
// steady 2 N with the peaks at rest: pressing Tare zeroes the shown force (the request goes
// through the capture session to the force thread, which owns the device). On a replayed session
// the button is disabled and says why.
#include "gui/force_panel.h"
#include "gui/main_window.h"

#include <acquisition/device_factory.h>
#include <hal/force_calibration.h>

#include <QPushButton>
#include <QRegularExpression>
#include <QTemporaryDir>
#include <QtTest>

namespace {

// The number in "1.99 N", or -1 for "--".
double shown_n(const palpation::gui::ForcePanel& p) {
  const auto m = QRegularExpression("^(\\d+\\.\\d\\d) N$").match(p.value_text());
  return m.hasMatch() ? m.captured(1).toDouble() : -1.0;
}

}  // namespace

class ForceTareTest : public QObject {
  Q_OBJECT

 private slots:
  void tareZeroesTheShownForce() {
    QTemporaryDir dir;
    const std::string calib = dir.path().toStdString() + "/force_calib.yaml";
    palpation::hal::FbgCalibration cal;
    cal.rest_wavelength_nm = {1529.9, 1540.0, 1550.1, 1560.0};  // the emulator's peaks sit at 1530, 1540, 1550, 1560
    cal.matrix_n_per_nm << 10, 0, -10, 0, 0, 10, 0, -10;      // -> fx = 2 N, fy = 0
    QVERIFY(palpation::hal::save_fbg_calibration(calib, cal));
    palpation::acquisition::DeviceSelection sel;
    sel.sim.seconds = 1.0;
    sel.force = "imon-emulator:amplitude_pm=0";
    sel.force_calib = calib;
    auto clock = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(sel, clock);
    QVERIFY2(devices, devices ? "" : devices.error().c_str());
    palpation::gui::MainWindowOptions wo;
    wo.show_right_eye_window = false;
    wo.autostart = false;
    palpation::gui::MainWindow window(std::move(*devices), clock, wo);
    window.resize(1000, 700);
    window.show();
    auto* panel = window.force_panel();
    QPushButton* tare = panel->tare_button();
    QVERIFY(!tare->isEnabled());  // not capturing yet
    window.session().start_capturing();
    QTRY_VERIFY_WITH_TIMEOUT(std::abs(shown_n(*panel) - 2.0) < 0.05, 5000);
    QTRY_VERIFY_WITH_TIMEOUT(tare->isEnabled(), 2000);
    QTest::mouseClick(tare, Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(panel->tare_status().contains("averaging the next 200 samples"), 3000);
    QTRY_VERIFY_WITH_TIMEOUT(shown_n(*panel) >= 0.0 && shown_n(*panel) < 0.02, 5000);
    window.session().stop_capturing();
    QVERIFY(!tare->isEnabled());
  }

  void tareAskedWhileNotCapturingSaysWhy() {
    palpation::acquisition::DeviceSelection sel;
    sel.sim.seconds = 1.0;
    auto clock = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(sel, clock);
    QVERIFY(devices);
    palpation::acquisition::CaptureSession session(std::move(devices->devices), clock);
    QVERIFY(session.force_supports_tare());  // the simulated rig tares too (docs/force.md)
    QSignalSpy spy(&session, &palpation::acquisition::CaptureSession::tareStarted);
    session.request_tare(200);
    QCOMPARE(spy.count(), 1);
    QCOMPARE(spy.at(0).at(0).toBool(), false);
    QVERIFY(spy.at(0).at(1).toString().contains("start capturing first"));
  }
};

QTEST_MAIN(ForceTareTest)
#include "force_tare_test.moc"

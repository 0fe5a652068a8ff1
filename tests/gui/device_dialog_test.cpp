// Capture > Devices...: the dialog lists the devices found (here an emulated kernel with two
// grabbers), offers them by serial, and "use these devices" puts the emulated grabbers into the
// running workstation: real frames of the test pattern arrive in the views.
#include "gui/device_dialog.h"
#include "gui/eye_view.h"
#include "gui/main_window.h"
#include "gui/video_panel.h"
#include "gui/workstation_options.h"

#include <hal/v4l2_emulator.h>

#include <QComboBox>
#include <QPlainTextEdit>
#include <QtTest>

#include <linux/videodev2.h>

using palpation::hal::SourceId;

class DeviceDialogTest : public QObject {
  Q_OBJECT

 private slots:
  void offersTheFoundDevicesAndSwitchesToThem() {
    auto options = palpation::gui::parse_workstation_options({"--sim-seconds", "2", "--no-autostart"});
    QVERIFY2(options, options ? "" : options.error().c_str());
    auto clock = std::make_shared<palpation::MonotonicClock>();
    auto devices = palpation::acquisition::make_rig_devices(options->devices, clock);
    QVERIFY2(devices, devices ? "" : devices.error().c_str());
    auto emu = std::make_shared<palpation::hal::V4l2Emulator>();
    for (const char* serial : {"V2U000111", "V2U000222"}) {
      palpation::hal::EmulatedGrabber g;
      g.serial = serial;
      emu->add(g);
    }
    palpation::gui::MainWindowOptions wo;
    wo.autostart = false;
    wo.selection = options->devices;
    wo.device_syscalls = emu;
    palpation::gui::MainWindow window(std::move(*devices), clock, wo);
    window.resize(1000, 700);
    window.show();
    window.open_device_dialog();
    auto* dialog = window.device_dialog();
    QVERIFY(dialog);
    QVERIFY(dialog->listing()->toPlainText().contains("2 video capture devices"));
    QVERIFY(dialog->listing()->toPlainText().contains("DVI2USB 3.0"));
    QVERIFY(dialog->left_box()->findText("v4l2:serial=V2U000111") >= 0);
    QVERIFY(dialog->right_box()->findText("v4l2:serial=V2U000222") >= 0);
    QVERIFY(dialog->left_box()->findText("v4l2-emulator:fps=30") >= 0);
    QCOMPARE(dialog->left(), std::string("sim"));

    const auto bad = window.use_devices("webcam", "sim");
    QVERIFY(!bad);
    QVERIFY(QString::fromStdString(bad.error()).contains("unknown device"));

    const auto ok = window.use_devices("v4l2-emulator:fps=30", "v4l2-emulator:fps=30,format=MJPG");
    QVERIFY2(ok, ok ? "" : ok.error().c_str());
    QVERIFY(window.session().is_capturing());
    QCOMPARE(window.selection().camera_right, std::string("v4l2-emulator:fps=30,format=MJPG"));
    QCOMPARE(window.session().device_name(palpation::acquisition::CaptureThread::Left),
             QString("v4l2-emulator:fps=30"));
    auto* video = window.video_panel();
    const auto shown = video->pairs_shown();
    QTRY_VERIFY_WITH_TIMEOUT(video->pairs_shown() > shown + 3, 5000);
    QCOMPARE(video->eye(SourceId::Left)->image().width(), 640);
    QCOMPARE(video->eye(SourceId::Right)->image().height(), 480);
    window.session().stop_capturing();
  }
};

QTEST_MAIN(DeviceDialogTest)
#include "device_dialog_test.moc"

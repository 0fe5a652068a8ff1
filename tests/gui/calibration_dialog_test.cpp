// CalibrationDialog offscreen: loads the real chessboard set, counts views, calibrates off
// the GUI thread (progress bar reaches the end, report and rectified preview shown), saves
// a file that loads back; pushed pairs without a board are counted but not usable; too few
// views is reported as an error, not a calibration.
#include "gui/calibration_dialog.h"

#include <tracking/calibration_io.h>

#include <QLabel>
#include <QProgressBar>
#include <QTemporaryDir>
#include <QtTest>

#include <opencv2/imgproc.hpp>

#include <filesystem>

namespace {
#ifdef PALPATION_SHARED_DATA_DIR
const QString kSet = QString(PALPATION_SHARED_DATA_DIR) + "/opencv_stereo_chessboard_9x6";
#else  // tests/gui does not define it: the same default place as the other tests
const QString kSet = QString(PALPATION_SOURCE_DIR) + "/../shared/data/opencv_stereo_chessboard_9x6";
#endif
}  // namespace

class CalibrationDialogTest : public QObject {
  Q_OBJECT

 private slots:
  void calibratesTheRealSetOffTheGuiThread() {
    if (!std::filesystem::exists((kSet + "/left01.jpg").toStdString())) QSKIP("real chessboard set absent");
    QTemporaryDir dir;
    palpation::gui::CalibrationDialog dialog(dir.path());
    dialog.resize(1000, 900);
    dialog.show();
    QVERIFY(QTest::qWaitForWindowExposed(&dialog));
    dialog.set_board(9, 6, 30.0);
    dialog.set_focus(4);
    QSignalSpy counts(&dialog, &palpation::gui::CalibrationDialog::viewCountChanged);
    QVERIFY2(dialog.loadPairs(kSet + "/left*.jpg", kSet + "/right*.jpg"), qPrintable(dialog.status_text()));
    QTRY_VERIFY_WITH_TIMEOUT(!dialog.busy(), 60000);
    QCOMPARE(dialog.pair_count(), 13);
    QCOMPARE(dialog.usable_count(), 13);
    QVERIFY(counts.count() >= 13);  // the count updated as views came in
    QSignalSpy done(&dialog, &palpation::gui::CalibrationDialog::calibrationFinished);
    dialog.startCalibration();
    QVERIFY(dialog.busy());  // running in the background, the GUI thread is free
    QTRY_VERIFY_WITH_TIMEOUT(done.count() == 1, 60000);
    QCOMPARE(done.first().first().toBool(), true);
    QVERIFY(dialog.outcome().has_value());
    QVERIFY(std::abs(dialog.outcome()->calibration.baseline() - 100.0) < 1.0);
    QVERIFY2(dialog.report_text().contains("pairs used 13 of 13"), qPrintable(dialog.report_text()));
    QVERIFY(dialog.report_text().contains("epipolar"));
    auto* bar = dialog.findChild<QProgressBar*>();
    QVERIFY(bar);
    QCOMPARE(bar->value(), bar->maximum());
    auto* rectified = dialog.findChild<QLabel*>("rectified_view");
    QVERIFY(rectified);
    QVERIFY(!rectified->pixmap(Qt::ReturnByValue).isNull());  // rectified pair with guide lines
    auto* corners = dialog.findChild<QLabel*>("corners_view");
    QVERIFY(corners && !corners->pixmap(Qt::ReturnByValue).isNull());
    auto* count = dialog.findChild<QLabel*>("view_count");
    QVERIFY(count && count->text().contains("13 usable of 13"));
    // For a look at the layout: CALIBRATION_DIALOG_SCREENSHOT=/tmp/x.png
    if (qEnvironmentVariableIsSet("CALIBRATION_DIALOG_SCREENSHOT"))
      dialog.grab().save(qEnvironmentVariable("CALIBRATION_DIALOG_SCREENSHOT"));
    QVERIFY2(dialog.saveCalibration(), qPrintable(dialog.status_text()));
    auto loaded = palpation::tracking::load_calibration(dialog.default_output_path().toStdString(), 4);
    QVERIFY2(loaded.ok(), loaded.ok() ? "" : loaded.error().c_str());
    QVERIFY(std::abs(loaded->baseline() - 100.0) < 1.0);
  }

  void pushedPairsAreCountedAndTooFewViewsIsAnError() {
    QTemporaryDir dir;
    palpation::gui::CalibrationDialog dialog(dir.path());
    dialog.show();
    cv::Mat blank(240, 320, CV_8UC3, cv::Scalar(120, 120, 120));
    cv::circle(blank, {100, 100}, 30, cv::Scalar(20, 20, 20), cv::FILLED);
    dialog.addPair(blank, blank.clone());
    dialog.addPair(blank, blank.clone());
    dialog.addPair(blank, cv::Mat(100, 100, CV_8UC3));  // sizes differ: refused
    QVERIFY(dialog.status_text().contains("different sizes"));
    QTRY_VERIFY_WITH_TIMEOUT(!dialog.busy(), 30000);
    QCOMPARE(dialog.pair_count(), 2);
    QCOMPARE(dialog.usable_count(), 0);
    QSignalSpy done(&dialog, &palpation::gui::CalibrationDialog::calibrationFinished);
    dialog.startCalibration();
    QTRY_VERIFY_WITH_TIMEOUT(done.count() == 1, 30000);
    QCOMPARE(done.first().first().toBool(), false);
    QVERIFY2(dialog.status_text().contains("no usable board"), qPrintable(dialog.status_text()));
    QVERIFY(!dialog.outcome().has_value());
    QVERIFY(!dialog.saveCalibration());  // nothing to save: no silent identity calibration
    QVERIFY(!QFile::exists(dialog.default_output_path()));
  }

  void badGlobsAreReported() {
    palpation::gui::CalibrationDialog dialog(QDir::tempPath());
    QVERIFY(!dialog.loadPairs("/nonexistent/left*.jpg", "/nonexistent/right*.jpg"));
    QVERIFY2(dialog.status_text().contains("no file matches"), qPrintable(dialog.status_text()));
  }
};

QTEST_MAIN(CalibrationDialogTest)
#include "calibration_dialog_test.moc"

#pragma once
// Stereo calibration dialog (thesis 2.2.1.1.1): collects chessboard views (pushed live from
// the grabbers through addPair(), or loaded from image files), shows the detected corners
// and a running view count, runs the calibration off the GUI thread with a progress bar,
// then shows the report and the rectified pair with horizontal guide lines, and saves the
// result (one entry per focus setting) to a per-user folder (~/.local/share/palpation/calib).
//
// Threading: board detection and calibration run in QtConcurrent workers; their results
// come back through QFutureWatcher (GUI thread). Only the GUI thread touches widgets.

#include <tracking/calibration.h>

#include <QDialog>
#include <QFutureWatcher>
#include <QString>

#include <deque>
#include <optional>
#include <vector>

class QCheckBox;
class QDoubleSpinBox;
class QLabel;
class QPlainTextEdit;
class QProgressBar;
class QPushButton;
class QSpinBox;

namespace palpation::gui {

class CalibrationDialog final : public QDialog {
  Q_OBJECT

 public:
  // output_dir: where Save writes (default: pipeline::user_calibration_dir(), per user and writable).
  explicit CalibrationDialog(QString output_dir = {}, QWidget* parent = nullptr);
  ~CalibrationDialog() override;

  int pair_count() const { return static_cast<int>(views_.size()); }  // pairs detected so far
  int usable_count() const;          // board found and sharp on both sides
  bool busy() const;                 // detection pending or calibration running
  const std::optional<tracking::CalibrationOutcome>& outcome() const { return outcome_; }
  QString status_text() const;       // last one-line status or error
  QString report_text() const;
  QString default_output_path() const;  // output_dir/endoscope.yaml

  // Board and focus setting used by the next calibration.
  void set_board(int cols, int rows, double square_mm);
  void set_focus(std::optional<int> focus);

 public slots:
  // Offers one stereo pair (grey or BGR, same size; copied). Its board is detected in the
  // background and the pair joins the set; the preview shows its corners.
  void addPair(cv::Mat left, cv::Mat right);
  // Loads image pairs from two globs (natural order); false with a status message on error.
  bool loadPairs(const QString& left_glob, const QString& right_glob);
  void clearPairs();
  // Starts the calibration of the current set in the background (no-op while busy).
  void startCalibration();
  // Stores the last calibration into `path` (default_output_path() if empty), merging with
  // other focus settings in the file. False with a status message on error.
  bool saveCalibration(const QString& path = {});

 signals:
  void viewCountChanged(int usable, int total);
  void calibrationFinished(bool ok);
  void saved(const QString& path);

 private:
  struct View {
    std::string name;
    cv::Mat left, right;  // grey
    tracking::PairDetection detection;
    cv::Size detected_pattern;  // board size the detection used
  };
  struct CalibrationJob {
    std::optional<tracking::CalibrationOutcome> outcome;
    std::string error;
    cv::Mat rectified_left, rectified_right;  // BGR with guide lines
  };

  void start_next_detection();
  void on_detection_done();
  void on_calibration_done();
  void show_corners(const View& v);
  void set_status(const QString& text);
  void update_counts();
  tracking::CalibrationOptions current_options() const;

  QString output_dir_;
  std::vector<View> views_;
  std::deque<View> pending_;
  std::optional<tracking::CalibrationOutcome> outcome_;
  // In flight until its result is collected (the watcher stops "running" before its
  // finished() signal reaches us).
  bool detecting_ = false;
  bool calibrating_ = false;
  QFutureWatcher<View> detect_watcher_;
  QFutureWatcher<CalibrationJob> calib_watcher_;

  QSpinBox* cols_ = nullptr;
  QSpinBox* rows_ = nullptr;
  QDoubleSpinBox* square_ = nullptr;
  QSpinBox* focus_ = nullptr;
  QCheckBox* refine_ = nullptr;
  QLabel* count_label_ = nullptr;
  QLabel* corners_view_ = nullptr;
  QLabel* rectified_view_ = nullptr;
  QLabel* status_label_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QPlainTextEdit* report_ = nullptr;
  QPushButton* load_button_ = nullptr;
  QPushButton* calibrate_button_ = nullptr;
  QPushButton* save_button_ = nullptr;
  QPushButton* clear_button_ = nullptr;
};

}  // namespace palpation::gui

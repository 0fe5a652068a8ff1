#include "gui/calibration_dialog.h"

#include "gui/frame_image.h"

#include <pipeline/data_files.h>
#include <tracking/calibration_images.h>
#include <tracking/calibration_io.h>
#include <tracking/rectifier.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <QCheckBox>
#include <QDir>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QInputDialog>
#include <QLabel>
#include <QPixmap>
#include <QPlainTextEdit>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QVBoxLayout>
#include <QtConcurrent>

#include <cmath>
#include <sstream>

namespace palpation::gui {
namespace {

using namespace palpation::tracking;

cv::Mat to_grey(const cv::Mat& m) {
  cv::Mat g;
  if (m.channels() == 3) cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  else if (m.channels() == 4) cv::cvtColor(m, g, cv::COLOR_BGRA2GRAY);
  else g = m.clone();
  return g;
}

// Left and right side by side (BGR), for the previews.
cv::Mat side_by_side(const cv::Mat& l, const cv::Mat& r) {
  cv::Mat out;
  cv::hconcat(l, r, out);
  return out;
}

QString number(double v, int decimals = 3) { return std::isfinite(v) ? QString::number(v, 'f', decimals) : "n/a"; }

QPixmap fit(const cv::Mat& bgr, int max_width) {
  QImage img = to_qimage(bgr);
  if (img.width() > max_width) img = img.scaledToWidth(max_width, Qt::SmoothTransformation);
  return QPixmap::fromImage(img);
}

}  // namespace

CalibrationDialog::CalibrationDialog(QString output_dir, QWidget* parent)
    : QDialog(parent),
      output_dir_(output_dir.isEmpty() ? QString::fromStdString(pipeline::user_calibration_dir()) : output_dir) {
  setWindowTitle("Stereo calibration");
  cols_ = new QSpinBox(this);
  cols_->setRange(3, 40);
  cols_->setValue(7);  // thesis: 7x5 inner corners
  rows_ = new QSpinBox(this);
  rows_->setRange(3, 40);
  rows_->setValue(5);
  square_ = new QDoubleSpinBox(this);
  square_->setRange(0.01, 1000.0);
  square_->setDecimals(3);
  square_->setValue(10.0);
  square_->setSuffix(" mm");
  focus_ = new QSpinBox(this);
  focus_->setRange(-1, 99);
  focus_->setValue(-1);
  focus_->setSpecialValueText("any");
  refine_ = new QCheckBox("refine intrinsics in the stereo step", this);

  auto* board_row = new QHBoxLayout;
  board_row->addWidget(cols_);
  board_row->addWidget(new QLabel("x", this));
  board_row->addWidget(rows_);
  board_row->addWidget(new QLabel("inner corners, square", this));
  board_row->addWidget(square_);
  board_row->addStretch();
  auto* form = new QFormLayout;
  form->addRow("Board", board_row);
  form->addRow("Focus setting", focus_);
  form->addRow("", refine_);

  count_label_ = new QLabel(this);
  count_label_->setObjectName("view_count");
  corners_view_ = new QLabel("no view yet", this);
  corners_view_->setObjectName("corners_view");
  corners_view_->setMinimumSize(320, 120);
  corners_view_->setAlignment(Qt::AlignCenter);
  rectified_view_ = new QLabel("not calibrated", this);
  rectified_view_->setObjectName("rectified_view");
  rectified_view_->setMinimumSize(320, 120);
  rectified_view_->setAlignment(Qt::AlignCenter);
  progress_ = new QProgressBar(this);
  progress_->setRange(0, 1);
  progress_->setValue(0);
  status_label_ = new QLabel(this);
  status_label_->setWordWrap(true);
  report_ = new QPlainTextEdit(this);
  report_->setReadOnly(true);
  report_->setMinimumHeight(140);

  load_button_ = new QPushButton("Load pairs...", this);
  clear_button_ = new QPushButton("Clear", this);
  calibrate_button_ = new QPushButton("Calibrate", this);
  save_button_ = new QPushButton("Save", this);
  save_button_->setEnabled(false);
  auto* close_button = new QPushButton("Close", this);
  auto* buttons = new QHBoxLayout;
  for (auto* b : {load_button_, clear_button_, calibrate_button_, save_button_}) buttons->addWidget(b);
  buttons->addStretch();
  buttons->addWidget(close_button);

  auto* layout = new QVBoxLayout(this);
  layout->addLayout(form);
  layout->addWidget(count_label_);
  layout->addWidget(new QLabel("Detected corners (last view):", this));
  layout->addWidget(corners_view_, 1);
  layout->addWidget(new QLabel("Rectified pair (guide lines should cross the same features):", this));
  layout->addWidget(rectified_view_, 1);
  layout->addWidget(progress_);
  layout->addWidget(status_label_);
  layout->addWidget(report_);
  layout->addLayout(buttons);

  connect(&detect_watcher_, &QFutureWatcher<View>::finished, this, &CalibrationDialog::on_detection_done);
  connect(&calib_watcher_, &QFutureWatcher<CalibrationJob>::finished, this, &CalibrationDialog::on_calibration_done);
  connect(calibrate_button_, &QPushButton::clicked, this, &CalibrationDialog::startCalibration);
  connect(save_button_, &QPushButton::clicked, this, [this] { saveCalibration(); });
  connect(clear_button_, &QPushButton::clicked, this, &CalibrationDialog::clearPairs);
  connect(close_button, &QPushButton::clicked, this, &QDialog::reject);
  connect(load_button_, &QPushButton::clicked, this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, "Folder with the image pairs");
    if (dir.isEmpty()) return;
    bool ok = false;
    const QString pattern = QInputDialog::getText(this, "Image pairs", "Left pattern; right pattern",
                                                  QLineEdit::Normal, "left*.jpg;right*.jpg", &ok);
    const QStringList parts = pattern.split(';');
    if (!ok || parts.size() != 2) return;
    loadPairs(dir + "/" + parts[0].trimmed(), dir + "/" + parts[1].trimmed());
  });
  // Board changes invalidate the detections: detect again with the new size.
  auto redetect = [this] {
    if (views_.empty() && pending_.empty()) return;
    std::vector<View> again = std::move(views_);
    views_.clear();
    for (auto& v : again) pending_.push_back(std::move(v));
    start_next_detection();
    update_counts();
  };
  connect(cols_, qOverload<int>(&QSpinBox::valueChanged), this, redetect);
  connect(rows_, qOverload<int>(&QSpinBox::valueChanged), this, redetect);
  update_counts();
}

CalibrationDialog::~CalibrationDialog() {
  pending_.clear();
  detect_watcher_.waitForFinished();
  calib_watcher_.waitForFinished();
}

int CalibrationDialog::usable_count() const {
  int n = 0;
  for (const auto& v : views_)
    n += v.detection.left.status == DetectionStatus::found && v.detection.right.status == DetectionStatus::found;
  return n;
}

bool CalibrationDialog::busy() const {
  return !pending_.empty() || detecting_ || calibrating_;
}

QString CalibrationDialog::status_text() const { return status_label_->text(); }
QString CalibrationDialog::report_text() const { return report_->toPlainText(); }
QString CalibrationDialog::default_output_path() const { return QDir(output_dir_).filePath("endoscope.yaml"); }

void CalibrationDialog::set_board(int cols, int rows, double square_mm) {
  square_->setValue(square_mm);
  cols_->setValue(cols);
  rows_->setValue(rows);
}

void CalibrationDialog::set_focus(std::optional<int> focus) { focus_->setValue(focus ? *focus : -1); }

CalibrationOptions CalibrationDialog::current_options() const {
  CalibrationOptions opt;
  opt.board.cols = cols_->value();
  opt.board.rows = rows_->value();
  opt.board.square_size = square_->value();
  opt.refine_intrinsics_in_stereo = refine_->isChecked();
  return opt;
}

void CalibrationDialog::set_status(const QString& text) { status_label_->setText(text); }

void CalibrationDialog::update_counts() {
  count_label_->setText(QString("Views: %1 usable of %2 pairs%3")
                            .arg(usable_count())
                            .arg(pair_count())
                            .arg(pending_.empty() ? QString() : QString(" (%1 being detected)").arg(pending_.size())));
  calibrate_button_->setEnabled(!calibrating_);
  emit viewCountChanged(usable_count(), pair_count());
}

void CalibrationDialog::addPair(cv::Mat left, cv::Mat right) {
  if (left.empty() || right.empty() || left.size() != right.size()) {
    set_status("pair ignored: empty images or left and right of different sizes");
    return;
  }
  if (!views_.empty() && views_.front().left.size() != left.size()) {
    set_status(QString("pair ignored: %1x%2 differs from the first pair's %3x%4")
                   .arg(left.cols).arg(left.rows).arg(views_.front().left.cols).arg(views_.front().left.rows));
    return;
  }
  View v;
  v.name = "view " + std::to_string(views_.size() + pending_.size() + 1);
  v.left = to_grey(left);
  v.right = to_grey(right);
  pending_.push_back(std::move(v));
  start_next_detection();
  update_counts();
}

bool CalibrationDialog::loadPairs(const QString& left_glob, const QString& right_glob) {
  auto paths = pair_image_globs(left_glob.toStdString(), right_glob.toStdString());
  if (!paths) {
    set_status(QString::fromStdString(paths.error()));
    return false;
  }
  auto pairs = load_image_pairs(*paths);
  if (!pairs) {
    set_status(QString::fromStdString(pairs.error()));
    return false;
  }
  for (auto& p : *pairs) {
    View v;
    v.name = p.name;
    v.left = p.left;
    v.right = p.right;
    pending_.push_back(std::move(v));
  }
  set_status(QString("loaded %1 pairs").arg(pairs->size()));
  start_next_detection();
  update_counts();
  return true;
}

void CalibrationDialog::clearPairs() {
  pending_.clear();
  views_.clear();
  outcome_.reset();
  save_button_->setEnabled(false);
  corners_view_->setText("no view yet");
  update_counts();
}

void CalibrationDialog::start_next_detection() {
  if (detecting_ || pending_.empty()) return;
  detecting_ = true;
  View v = std::move(pending_.front());
  pending_.pop_front();
  const CalibrationOptions opt = current_options();
  detect_watcher_.setFuture(QtConcurrent::run([v = std::move(v), opt]() mutable {
    v.detection = detect_pair({v.name, v.left, v.right}, opt.board, opt.detection);
    v.detected_pattern = opt.board.pattern_size();
    return v;
  }));
}

void CalibrationDialog::on_detection_done() {
  detecting_ = false;
  View v = detect_watcher_.result();
  // A board-size change while this ran: the result is stale, detect it again.
  const CalibrationOptions opt = current_options();
  if (v.detected_pattern != opt.board.pattern_size()) {
    pending_.push_front(std::move(v));
  } else {
    show_corners(v);
    views_.push_back(std::move(v));
  }
  start_next_detection();
  update_counts();
}

void CalibrationDialog::show_corners(const View& v) {
  cv::Mat l, r;
  cv::cvtColor(v.left, l, cv::COLOR_GRAY2BGR);
  cv::cvtColor(v.right, r, cv::COLOR_GRAY2BGR);
  const cv::Size pattern(cols_->value(), rows_->value());
  for (auto [img, det] : {std::pair<cv::Mat*, const BoardDetection*>{&l, &v.detection.left}, {&r, &v.detection.right}}) {
    if (!det->corners.empty())
      cv::drawChessboardCorners(*img, pattern, det->corners, det->status == DetectionStatus::found);
    const std::string label = std::string(to_string(det->status)) +
                              (std::isfinite(det->edge_width_px) ? " edge " + number(det->edge_width_px, 1).toStdString() + " px" : "");
    cv::putText(*img, label, {10, 30}, cv::FONT_HERSHEY_SIMPLEX, 0.8,
                det->status == DetectionStatus::found ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 0, 255), 2);
  }
  corners_view_->setPixmap(fit(side_by_side(l, r), 900));
}

void CalibrationDialog::startCalibration() {
  if (calibrating_) return;
  if (!pending_.empty() || detecting_) {
    set_status("still detecting boards; calibrate when the view count is final");
    return;
  }
  if (views_.empty()) {
    set_status("no views: load image pairs or capture some first");
    return;
  }
  std::vector<PairDetection> detections;
  std::vector<StereoImagePair> images;
  for (const auto& v : views_) {
    detections.push_back(v.detection);
    images.push_back({v.name, v.left, v.right});
  }
  const CalibrationOptions opt = current_options();
  progress_->setRange(0, 4);
  progress_->setValue(0);
  set_status("calibrating...");
  outcome_.reset();
  save_button_->setEnabled(false);
  calibrate_button_->setEnabled(false);
  QPointer<QProgressBar> bar(progress_);
  CalibrationProgress progress = [bar](int step, int total, const std::string&) {
    // Worker thread: hand the value to the GUI thread.
    QMetaObject::invokeMethod(bar, [bar, step, total] {
      if (bar) {
        bar->setRange(0, total);
        bar->setValue(step);
      }
    }, Qt::QueuedConnection);
  };
  calibrating_ = true;
  calib_watcher_.setFuture(QtConcurrent::run([detections, images, opt, progress] {
    CalibrationJob job;
    auto r = calibrate_stereo_from_detections(detections, opt, progress);
    if (!r) {
      job.error = r.error();
      return job;
    }
    job.outcome = *r;
    // Rectified preview of the first used pair, with guide lines every 32 rows.
    auto rect = StereoRectifier::create(r->calibration, images.front().left.size());
    if (rect) {
      std::size_t k = 0;
      while (k + 1 < images.size() && r->report.pairs[k].verdict != PairVerdict::used) ++k;
      cv::Mat rl, rr;
      if (rect->rectify(images[k].left, images[k].right, rl, rr)) {
        cv::cvtColor(rl, job.rectified_left, cv::COLOR_GRAY2BGR);
        cv::cvtColor(rr, job.rectified_right, cv::COLOR_GRAY2BGR);
        for (cv::Mat* m : {&job.rectified_left, &job.rectified_right})
          for (int y = 16; y < m->rows; y += 32) cv::line(*m, {0, y}, {m->cols - 1, y}, cv::Scalar(0, 255, 0), 1);
      }
    }
    return job;
  }));
}

void CalibrationDialog::on_calibration_done() {
  calibrating_ = false;
  const CalibrationJob job = calib_watcher_.result();
  calibrate_button_->setEnabled(true);
  if (!job.outcome) {
    progress_->setValue(0);
    set_status(QString::fromStdString("calibration failed: " + job.error));
    report_->setPlainText(status_text());
    emit calibrationFinished(false);
    return;
  }
  outcome_ = job.outcome;
  const auto& rep = outcome_->report;
  const auto& c = outcome_->calibration;
  progress_->setValue(progress_->maximum());
  QString text;
  text += QString("pairs used %1 of %2\n").arg(rep.pairs_used).arg(rep.pairs_found);
  text += QString("RMS left %1 px, right %2 px, stereo %3 px\n")
              .arg(number(rep.rms_left_px)).arg(number(rep.rms_right_px)).arg(number(rep.rms_stereo_px));
  text += QString("rectified epipolar |y_l - y_r|: mean %1 px, RMS %2 px, max %3 px\n")
              .arg(number(rep.epipolar.mean_px)).arg(number(rep.epipolar.rms_px)).arg(number(rep.epipolar.max_px));
  text += QString("baseline %1 %2, T = [%3, %4, %5]\n")
              .arg(number(rep.baseline)).arg(QString::fromStdString(c.unit))
              .arg(number(c.T.at<double>(0))).arg(number(c.T.at<double>(1))).arg(number(c.T.at<double>(2)));
  text += QString("fx, fy left %1, %2 px; right %3, %4 px; rectified f %5 px\n")
              .arg(number(rep.fx_left_px, 1)).arg(number(rep.fy_left_px, 1)).arg(number(rep.fx_right_px, 1))
              .arg(number(rep.fy_right_px, 1)).arg(number(rep.rectified_focal_px, 1));
  text += QString("coverage: left %1 %, right %2 % of the image grid\n")
              .arg(number(100 * rep.coverage_left_fraction, 0)).arg(number(100 * rep.coverage_right_fraction, 0));
  text += "per view (stereo RMS px):\n";
  for (const auto& p : rep.pairs)
    text += QString("  %1: %2\n").arg(QString::fromStdString(p.name))
                .arg(p.verdict == PairVerdict::used ? number(p.rms_stereo_px) : QString(to_string(p.verdict)));
  report_->setPlainText(text);
  if (!job.rectified_left.empty()) rectified_view_->setPixmap(fit(side_by_side(job.rectified_left, job.rectified_right), 900));
  set_status(QString("calibrated: stereo RMS %1 px, baseline %2 %3")
                 .arg(number(rep.rms_stereo_px)).arg(number(rep.baseline)).arg(QString::fromStdString(c.unit)));
  save_button_->setEnabled(true);
  emit calibrationFinished(true);
}

bool CalibrationDialog::saveCalibration(const QString& path) {
  if (!outcome_) {
    set_status("nothing to save: calibrate first");
    return false;
  }
  const QString file = path.isEmpty() ? default_output_path() : path;
  QDir().mkpath(QFileInfo(file).absolutePath());
  StereoCalibration c = outcome_->calibration;
  c.focus = focus_->value() >= 0 ? std::optional<int>(focus_->value()) : std::nullopt;
  if (auto st = store_calibration(file.toStdString(), c); !st) {
    set_status(QString::fromStdString(st.error()));
    return false;
  }
  set_status("saved " + file);
  emit saved(file);
  return true;
}

}  // namespace palpation::gui

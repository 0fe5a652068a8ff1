#include "gui/main_window.h"

#include "gui/calibration_dialog.h"
#include "gui/control_bar.h"
#include "gui/eye_view.h"
#include "gui/force_panel.h"
#include "gui/palpation_panel.h"
#include "gui/right_eye_output.h"
#include "gui/video_panel.h"

#include <QAction>
#include <QApplication>
#include <QFrame>
#include <QLabel>
#include <QMenuBar>
#include <QStatusBar>
#include <QVBoxLayout>

#include <tracking/calibration_io.h>

#include <opencv2/imgproc.hpp>

namespace palpation::gui {

using acquisition::CaptureSession;
using acquisition::CaptureThread;

namespace {

QFrame* framed(QWidget* content, QWidget* parent) {
  auto* frame = new QFrame(parent);
  frame->setFrameShape(QFrame::StyledPanel);
  auto* l = new QVBoxLayout(frame);
  l->setContentsMargins(8, 6, 8, 6);
  l->addWidget(content);
  return frame;
}

}  // namespace

MainWindow::MainWindow(acquisition::RigDevices devices, std::shared_ptr<const Clock> clock, MainWindowOptions options,
                       QWidget* parent)
    : QMainWindow(parent), clock_(std::move(clock)), options_(options) {
  setWindowTitle(tr("Palpation workstation"));
  session_ = std::make_unique<CaptureSession>(std::move(devices.devices), clock_);
  rig_ = std::move(devices);

  auto* central = new QWidget(this);
  auto* layout = new QVBoxLayout(central);
  layout->setContentsMargins(8, 8, 8, 4);
  layout->setSpacing(8);
  controls_ = new ControlBar(*session_, central);
  video_ = new VideoPanel(clock_, central);
  force_ = new ForcePanel(clock_, central);
  force_->set_target_n(options_.target_force_n);
  palpation_ = new PalpationPanel(central);
  palpation_->set_target_force_n(options_.target_force_n);
  layout->addWidget(framed(controls_, central));
  layout->addWidget(video_, 3);
  layout->addWidget(framed(force_, central), 2);
  layout->addWidget(framed(palpation_, central));
  setCentralWidget(central);

  source_label_ = new QLabel(QString::fromStdString(rig_.description), this);
  error_label_ = new QLabel(this);
  error_label_->setStyleSheet("color: #c62828; font-weight: bold;");
  statusBar()->addWidget(source_label_);
  statusBar()->addPermanentWidget(error_label_);

  right_eye_ = new RightEyeOutput(this);
  right_eye_->set_frame_processor([this](cv::Mat& right, const hal::StereoPair&) { draw_right_eye(right); });
  right_eye_->set_force_banner(false);  // the processor draws the force cue on the frame
  connect(palpation_, &PalpationPanel::stiffnessMapChanged, this, [this] {
    eye_overlay_.set_map(palpation_->published_map());
    view_overlay_.set_map(palpation_->published_map());
    if (last_shown_pair_ && !latest_pair_) {  // redraw now, also when capture is stopped
      latest_pair_ = last_shown_pair_;
      show_latest_pair();
    }
  });

  connect(session_.get(), &CaptureSession::pairReady, this, &MainWindow::on_pair, Qt::QueuedConnection);
  connect(session_.get(), &CaptureSession::forceSamples, force_, &ForcePanel::add_samples, Qt::QueuedConnection);
  connect(session_.get(), &CaptureSession::capturingChanged, video_, &VideoPanel::set_capturing);
  connect(session_.get(), &CaptureSession::capturingChanged, force_, &ForcePanel::set_capturing);
  connect(session_.get(), &CaptureSession::deviceStatusChanged, this, &MainWindow::on_device_status,
          Qt::QueuedConnection);
  right_eye_timer_.setInterval(50);
  connect(&right_eye_timer_, &QTimer::timeout, this, &MainWindow::update_right_eye);
  right_eye_timer_.start();

  build_menus();
  load_calibration();
  if (options_.right_eye_screen >= 0) {
    if (Status st = right_eye_->show_on_screen(options_.right_eye_screen); !st) error_label_->setText(QString::fromStdString(st.error()));
  }
  if (options_.autostart) session_->start_capturing();
}

MainWindow::~MainWindow() {
  // Join the capture threads before the panels they signal go away.
  session_->stop_capturing();
}

void MainWindow::build_menus() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(tr("&Quit"), this, &QWidget::close, QKeySequence::Quit);
  QMenu* capture = menuBar()->addMenu(tr("&Capture"));
  QAction* start = capture->addAction(tr("&Start Capturing"), session_.get(), &CaptureSession::start_capturing);
  QAction* stop = capture->addAction(tr("S&top Capturing"), session_.get(), &CaptureSession::stop_capturing);
  auto sync = [this, start, stop] {
    start->setEnabled(!session_->is_capturing());
    stop->setEnabled(session_->is_capturing());
  };
  connect(session_.get(), &CaptureSession::capturingChanged, this, sync);
  sync();
  QMenu* tools = menuBar()->addMenu(tr("&Tools"));
  tools->addAction(tr("Stereo &calibration..."), this, &MainWindow::open_calibration);
  tools->addAction(tr("&Add current pair to calibration"), this, &MainWindow::add_pair_to_calibration,
                   QKeySequence(Qt::Key_F5));
  QMenu* view = menuBar()->addMenu(tr("&View"));
  QAction* eye = view->addAction(tr("&Right-eye output"));
  eye->setCheckable(true);
  connect(eye, &QAction::toggled, this, [this](bool on) {
    if (!on) {
      right_eye_->hide();
    } else if (options_.right_eye_screen >= 0) {
      right_eye_->show_on_screen(options_.right_eye_screen);
    } else {
      right_eye_->show();  // windowed; Esc closes it
    }
  });
  view->addSeparator();
  rectify_action_ = view->addAction(tr("Rectified &frames"));
  rectify_action_->setCheckable(true);
  rectify_action_->setChecked(options_.rectified);
  rectify_action_->setEnabled(false);  // until the calibration is known to fit the cameras
  show_map_action_ = view->addAction(tr("Show &stiffness map"));
  show_map_action_->setCheckable(true);
  show_map_action_->setChecked(options_.show_stiffness_map);
  auto redraw = [this] {
    if (last_shown_pair_ && !latest_pair_) {
      latest_pair_ = last_shown_pair_;
      show_latest_pair();
    }
  };
  connect(rectify_action_, &QAction::toggled, this, redraw);
  connect(show_map_action_, &QAction::toggled, this, redraw);
}

void MainWindow::set_calibration_error(const QString& message) {
  calibration_error_ = message;
  rectify_action_->setEnabled(false);
  rectify_action_->setToolTip(message);
  statusBar()->showMessage(message);  // stays until replaced: the toggle is off for this reason
}

void MainWindow::load_calibration() {
  if (options_.calibration_file.empty()) {
    set_calibration_error(tr("no calibration: raw frames only (--calib FILE)"));
    return;
  }
  auto c = tracking::load_calibration(options_.calibration_file, options_.focus);
  if (!c) {
    set_calibration_error(QString::fromStdString("--calib " + options_.calibration_file + ": " + c.error()));
    return;
  }
  active_calibration_ = std::move(c.value());
}

void MainWindow::check_calibration_against(cv::Size camera_size) {
  // Once, on the first pair: the maps are built for the camera's size; a calibration of
  // another size is refused (never a silent identity fallback).
  calibration_checked_ = true;
  if (!active_calibration_) return;
  auto r = tracking::StereoRectifier::create(*active_calibration_, camera_size);
  if (!r) {
    set_calibration_error(QString::fromStdString("--calib " + options_.calibration_file + ": " + r.error()));
    return;
  }
  rectifier_ = std::move(r.value());
  calibration_error_.clear();
  rectify_action_->setEnabled(true);
  rectify_action_->setToolTip(QString::fromStdString(options_.calibration_file));
}

void MainWindow::draw_right_eye(cv::Mat& right) {
  if (right.channels() == 1) cv::cvtColor(right, right, cv::COLOR_GRAY2BGR);
  if (right.type() != CV_8UC3) return;
  const auto f = force_->current();  // nullopt when invalid or stale
  eye_overlay_.draw(right, f ? f->f_n : 0.0, force_->target_n(), f.has_value());
}

void MainWindow::on_pair(const hal::StereoPair& pair) {
  // Coalesce: if the GUI fell behind, only the newest pair is converted and drawn.
  latest_pair_ = pair;
  if (pair_scheduled_) return;
  pair_scheduled_ = true;
  QTimer::singleShot(0, this, &MainWindow::show_latest_pair);
}

void MainWindow::show_latest_pair() {
  pair_scheduled_ = false;
  if (!latest_pair_) return;
  if (!calibration_checked_ && !latest_pair_->left.image.empty()) check_calibration_against(latest_pair_->left.image.size());
  hal::StereoPair shown = *latest_pair_;  // cv::Mat headers: no pixel copy
  if (rectify_action_->isChecked() && rectifier_ &&
      rectifier_->rectify(shown.left.image, shown.right.image, rect_left_, rect_right_)) {
    shown.left.image = rect_left_;
    shown.right.image = rect_right_;
  }
  if (right_eye_->isVisible()) right_eye_->show_pair(shown);  // copies the right frame before drawing
  if (show_map_action_->isChecked() && view_overlay_.has_map() && !shown.right.image.empty()) {
    if (shown.right.image.channels() == 1) cv::cvtColor(shown.right.image, view_right_, cv::COLOR_GRAY2BGR);
    else shown.right.image.copyTo(view_right_);
    if (view_right_.type() == CV_8UC3) view_overlay_.draw_map_only(view_right_);
    shown.right.image = view_right_;
  }
  video_->show_pair(shown);
  last_shown_pair_ = std::move(latest_pair_);  // raw, for calibration
  latest_pair_.reset();
}

void MainWindow::open_calibration() {
  if (!calibration_) calibration_ = new CalibrationDialog(QString(), this);
  calibration_->show();
  calibration_->raise();
}

void MainWindow::add_pair_to_calibration() {
  // The pair the user is looking at goes to the chessboard set (F5 while the board is held still).
  if (!last_shown_pair_) {
    statusBar()->showMessage(tr("no frame to add: start capturing first"), 3000);
    return;
  }
  open_calibration();
  calibration_->addPair(last_shown_pair_->left.image, last_shown_pair_->right.image);
}

void MainWindow::on_device_status(CaptureThread, const QString&) {
  QStringList problems;
  for (int i = 0; i < acquisition::kCaptureThreadCount; ++i) {
    const QString s = session_->device_status(static_cast<CaptureThread>(i));
    if (!s.isEmpty()) problems << s;
  }
  error_label_->setText(problems.join("  |  "));
}

void MainWindow::update_right_eye() {
  if (!right_eye_->isVisible()) return;
  right_eye_->set_force(force_->current(), force_->target_n());
  right_eye_->set_stale(video_->eye(hal::SourceId::Right)->feed_state() != FeedState::Live);
}

}  // namespace palpation::gui

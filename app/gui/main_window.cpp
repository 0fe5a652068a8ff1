#include "gui/main_window.h"

#include "gui/calibration_dialog.h"
#include "gui/control_bar.h"
#include "gui/device_dialog.h"
#include "gui/eye_view.h"
#include "gui/force_panel.h"
#include "gui/live_palpation_panel.h"
#include "gui/palpation_panel.h"
#include "gui/record_panel.h"
#include "gui/replay_panel.h"
#include "gui/surface_panel.h"
#include "gui/tracking_panel.h"
#include "gui/right_eye_output.h"
#include "gui/video_panel.h"

#include <QAction>
#include <QApplication>
#include <QFileDialog>
#include <QFrame>
#include <QLabel>
#include <QHBoxLayout>
#include <QMenuBar>
#include <QPushButton>
#include <QShortcut>
#include <QSignalBlocker>
#include <QStatusBar>
#include <QTabWidget>
#include <QVBoxLayout>

#include <pipeline/recording.h>
#include <pipeline/track_csv.h>
#include <stiffness/grouping.h>
#include <tracking/calibration_io.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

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
  const auto recording_metadata = pipeline::recording_metadata(options_.selection, devices);  // while the devices are here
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
  // Tare: the button asks, the capture session's force thread (which owns the device) does it.
  force_->set_tare_available(session_->force_supports_tare(),
                             session_->has_force() ? tr("%1 cannot tare (a replayed session's force is what was recorded)")
                                                         .arg(session_->device_name(CaptureThread::Force))
                                                   : tr("No force sensor"));
  connect(force_, &ForcePanel::tareRequested, session_.get(), [this] { session_->request_tare(200); });
  connect(session_.get(), &CaptureSession::tareStarted, force_, &ForcePanel::tare_started, Qt::QueuedConnection);
  palpation_ = new PalpationPanel(central);
  palpation_->set_target_force_n(options_.target_force_n);
  tracking_ = new TrackingPanel(central);
  live_palpation_ = new LivePalpationPanel(central);
  live_palpation_->set_canvas_provider([this] { return shown_frame_ ? shown_frame_->left_bgr : cv::Mat(); });
  RecordPanelContext rc;
  rc.session = session_.get();
  rc.metadata = recording_metadata;
  rc.rig = &rig_;
  rc.calibration_file = options_.calibration_file;
  rc.folder = options_.record_folder.empty() ? std::string("sessions") : options_.record_folder;
  rc.clock = clock_;
  record_ = new RecordPanel(rc, central);
  replay_ = new ReplayPanel(central);
  surface_ = new SurfacePanel(central);
  layout->addWidget(framed(controls_, central));
  layout->addWidget(framed(record_, central));
  layout->addWidget(video_, 4);
  layout->addWidget(framed(replay_, central));
  auto* signals_row = new QHBoxLayout;
  signals_row->addWidget(framed(force_, central), 1);
  signals_row->addWidget(framed(tracking_, central), 1);
  layout->addLayout(signals_row, 2);
  // Palpation (the tool and its presses) and the lung surface share the space below the views.
  auto* analyses = new QTabWidget(central);
  analyses->addTab(live_palpation_, tr("Palpation"));
  analyses->addTab(surface_, tr("Surface (strain)"));
  layout->addWidget(analyses, 2);
  layout->addWidget(framed(palpation_, central));
  setCentralWidget(central);

  source_label_ = new QLabel(QString::fromStdString(rig_.description), this);
  error_label_ = new QLabel(this);
  error_label_->setStyleSheet("color: #c62828; font-weight: bold;");
  statusBar()->addWidget(source_label_);
  statusBar()->addPermanentWidget(error_label_);

  right_eye_ = new RightEyeOutput(this);
  // The live pipeline composes the surgeon's frame (map, tool, force cue) on its worker.
  right_eye_->set_force_banner(false);
  right_eye_->set_paint_observer([this](double frame_time_s) {
    // Once per frame: later repaints of the same frame (the 50 ms force/stale refresh) are not it.
    if (!shown_frame_ || shown_frame_->time_s != frame_time_s || frame_time_s == last_painted_time_s_) return;
    last_painted_time_s_ = frame_time_s;
    const double now = clock_->now_s();
    eye_from_timestamp_ms_.add_ms((now - shown_frame_->time_s) * 1000.0);
    eye_from_pipeline_ms_.add_ms((now - shown_frame_->received_s) * 1000.0);
  });
  connect(palpation_, &PalpationPanel::stiffnessMapChanged, this, [this] {
    if (!live_points_seen_) show_analysed_map_on_view();
    if (live_) {
      const auto& m = palpation_->published_map();
      live_->set_reference_map(m ? m->left : stiffness::StiffnessMap{}, m ? m->mean_disparity_px : std::nan(""));
    }
    redraw_views();  // now, also when capture is stopped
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
  start_live_pipeline();
  start_surface_pipeline();
  if (options_.right_eye_screen >= 0) {
    if (Status st = right_eye_->show_on_screen(options_.right_eye_screen); !st) error_label_->setText(QString::fromStdString(st.error()));
  } else if (options_.show_right_eye_window) {
    right_eye_->setWindowFlag(Qt::FramelessWindowHint, false);  // a movable window beside the main one
    right_eye_->show();
  }
  {
    const QSignalBlocker block(right_eye_action_);
    right_eye_action_->setChecked(right_eye_->isVisible());
  }
  // Capturing and replaying are two sources of the same views: starting one ends the other.
  connect(session_.get(), &CaptureSession::capturingChanged, this, [this](bool on) {
    if (on && player_) close_session();
  });
  if (!options_.open_session.empty()) {
    if (Status st = open_session(QString::fromStdString(options_.open_session)); !st)
      error_label_->setText(QString::fromStdString(st.error()));
  } else if (options_.autostart) {
    session_->start_capturing();
  }
}

Status MainWindow::open_session(const QString& dir) {
  acquisition::SessionPlayerOptions po;
  po.start_paused = true;
  auto player = acquisition::SessionPlayer::open(dir.toStdString(), po, clock_);
  if (!player) return Status::failure(player.error());
  if (record_->recording()) (void)record_->stop_recording();
  close_session();
  session_->stop_capturing();
  live_->restart_stream();
  player_ = std::move(player.value());
  acquisition::SessionPlayer* p = player_.get();
  pipeline::LivePipeline* live = live_.get();
  using acquisition::SessionPlayer;
  // As for the capture session: views and force panel queued, the pipeline direct (it only
  // queues); a seek restarts the pipeline's stream before the first pair after it.
  connect(p, &SessionPlayer::pairReady, this, &MainWindow::on_pair, Qt::QueuedConnection);
  connect(p, &SessionPlayer::forceSamples, force_, &ForcePanel::add_samples, Qt::QueuedConnection);
  connect(p, &SessionPlayer::pairReady, live, [live](const hal::StereoPair& pair) { live->submit_pair(pair); },
          Qt::DirectConnection);
  connect(p, &SessionPlayer::forceSamples, live, [live](const std::vector<hal::ForceSample>& s) { live->submit_force(s); },
          Qt::DirectConnection);
  connect(p, &SessionPlayer::seeked, live, [live](qint64) { live->restart_stream(); }, Qt::DirectConnection);
  // The surface's strain history does not survive a jump: tracking stops (Start again).
  connect(p, &SessionPlayer::seeked, live_surface_.get(), [ls = live_surface_.get()](qint64) { ls->stop(); },
          Qt::DirectConnection);
  connect(p, &SessionPlayer::positionChanged, replay_, &ReplayPanel::show_position, Qt::QueuedConnection);
  connect(p, &SessionPlayer::playingChanged, replay_, &ReplayPanel::show_playing, Qt::QueuedConnection);
  connect(p, &SessionPlayer::playingChanged, video_, [this](bool playing) { video_->set_paused(!playing); },
          Qt::QueuedConnection);
  connect(p, &SessionPlayer::finishedPlaying, replay_, [this] {
    replay_->show_playing(false);
    video_->set_paused(true);
  }, Qt::QueuedConnection);
  connect(p, &SessionPlayer::playerError, this, [this](const QString& m) { error_label_->setText(m); },
          Qt::QueuedConnection);
  replay_->set_player(p, dir);
  video_->set_capturing(true);
  video_->set_paused(true);
  force_->set_capturing(true);
  source_label_->setText(tr("replay of %1 (%2 pairs)").arg(dir).arg(p->frame_count()));
  // The session's own calibration is what its frames need; the live pipeline runs with the
  // active one, so say when they differ.
  const std::string own = p->session().calibration_path();
  if (!own.empty() && active_calibration_) {
    auto c = tracking::load_calibration(own);
    if (c && (cv::norm(c->P1, active_calibration_->P1, cv::NORM_INF) > 1e-6 ||
              cv::norm(c->P2, active_calibration_->P2, cv::NORM_INF) > 1e-6))
      error_label_->setText(tr("the session's calibration differs from the active one: restart with --calib %1")
                                .arg(QString::fromStdString(own)));
  }
  p->step(1);  // show the first frame
  return Status::success();
}

void MainWindow::close_session() {
  if (!player_) return;
  player_->stop();  // no signal after it returns
  player_.reset();
  replay_->set_player(nullptr, QString());
  video_->set_paused(false);
  if (!session_->is_capturing()) {  // (a capture starting is what closed it)
    video_->set_capturing(false);
    force_->set_capturing(false);
  }
  live_->restart_stream();
  source_label_->setText(QString::fromStdString(rig_.description));
}

MainWindow::~MainWindow() {
  // Join the capture threads, then the pipeline's, before the panels they signal go away.
  finish_live();
}

void MainWindow::start_live_pipeline() {
  pipeline::LivePipelineOptions po;
  po.palpation.analysis.segmentation.target_force_n = options_.target_force_n;
  po.palpation.analysis.contrast.homogeneous_cv = -1;  // per-feature default, as palpation analyze
  po.safety_max_n = options_.safety_max_n;
  po.output_dir = options_.live_out;
  po.output_option = "--live-out";
  live_ = std::make_unique<pipeline::LivePipeline>(active_calibration_, clock_, po);
  pipeline::LivePipeline* live = live_.get();
  if (Status o = live->output_status(); !o) error_label_->setText(QString::fromStdString(o.error()));
  connect(live, &pipeline::LivePipeline::pipelineError, this,
          [this](const QString& msg) { error_label_->setText(tr("live pipeline: %1").arg(msg)); }, Qt::QueuedConnection);
  // Direct: the capture threads only queue into the pipeline (it never blocks them).
  connect(session_.get(), &CaptureSession::pairReady, live, [live](const hal::StereoPair& p) { live->submit_pair(p); },
          Qt::DirectConnection);
  connect(session_.get(), &CaptureSession::forceSamples, live,
          [live](const std::vector<hal::ForceSample>& s) { live->submit_force(s); }, Qt::DirectConnection);
  // Queued to the GUI thread (the pipeline emits from its workers).
  connect(live, &pipeline::LivePipeline::frameAvailable, this, &MainWindow::show_latest_live_frame, Qt::QueuedConnection);
  connect(live, &pipeline::LivePipeline::palpationChanged, this,
          [this](std::shared_ptr<const pipeline::PalpationSnapshot> snap) {
            live_palpation_->show_snapshot(snap);
            const std::size_t n = snap->analysis ? snap->analysis->points.size() : 0;
            if (n < annotated_points_) annotated_points_ = 0;  // the map was reset
            if (auto* rec = record_ ? record_->recorder() : nullptr) {
              for (std::size_t i = annotated_points_; i < n; ++i) {
                const auto& pt = snap->analysis->points[i];
                hal::session::PalpatedPointAnnotation a;
                a.x_px = pt.press.contact_px.x;
                a.y_px = pt.press.contact_px.y;
                a.label = "press " + std::to_string(i + 1) + ": " + stiffness::to_string(pt.cls) +
                          (std::isfinite(pt.elastic_depth_mm)
                               ? ", elastic depth " + pipeline::format_fixed(pt.elastic_depth_mm, 2) + " mm"
                               : std::string(", not measured")) +
                          " (at " + std::to_string(n) + " points)";
                rec->add_palpated_point(pt.press.t_contact_s, a);
              }
            }
            annotated_points_ = n;
            const bool has_points = snap->analysis && !snap->analysis->points.empty();
            if (has_points) {
              view_map_.set_moved_map(snap->map, snap->mean_disparity_px, snap->right_map, ++view_map_key_);
              if (!live_points_seen_) {  // the map grows on the right view, in its own (rectified) pixels
                if (rectify_action_->isEnabled()) rectify_action_->setChecked(true);
                show_map_action_->setChecked(true);
              }
              live_points_seen_ = true;
            } else if (live_points_seen_) {  // reset
              live_points_seen_ = false;
              show_analysed_map_on_view();
            }
          },
          Qt::QueuedConnection);
  connect(live, &pipeline::LivePipeline::clickFinished, this,
          [this](bool ok, const QString& msg) {
            tracking_->show_click_result(ok, msg);
            statusBar()->showMessage(msg, 8000);
          },
          Qt::QueuedConnection);
  connect(live_palpation_, &LivePalpationPanel::resetRequested, this, [this] { live_->reset_map(); });
  // The right eye's cue follows the force panel's target (the analysis keeps the one it started with).
  connect(force_, &ForcePanel::targetChanged, this, [this](double n) { live_->set_target_force_n(n); });
  connect(video_->eye(hal::SourceId::Left), &EyeView::imageClicked, this, &MainWindow::on_left_view_clicked);
  connect(video_->eye(hal::SourceId::Right), &EyeView::imageClicked, this, [this](QPointF, Qt::MouseButton b) {
    if (b == Qt::RightButton) live_->stop_tracking();
    else statusBar()->showMessage(tr("click the tool tip in the LEFT view to track it"), 5000);
  });
  auto* esc = new QShortcut(QKeySequence(Qt::Key_Escape), this);
  connect(esc, &QShortcut::activated, this, [this] { live_->stop_tracking(); });
  // GUI-thread responsiveness: how late a 5 ms heartbeat fires.
  heartbeat_.setInterval(5);
  heartbeat_.setTimerType(Qt::PreciseTimer);
  connect(&heartbeat_, &QTimer::timeout, this, [this] {
    const double now = clock_->now_s();
    // From 1 s on: the window's creation and first layout are not the running loop.
    if (heartbeat_last_s_ >= 1.0) gui_stall_ms_.add_ms(std::max(0.0, (now - heartbeat_last_s_) * 1000.0 - 5.0));
    heartbeat_last_s_ = now;
  });
  if (options_.measure_gui) heartbeat_.start();  // 200 wake-ups a second: only when measuring
}

void MainWindow::click_rectified(QPointF px, double at_time_s) {
  live_->request_click(cv::Point2d(px.x(), px.y()), at_time_s, false);
  annotate_click(cv::Point2d(px.x(), px.y()), false);
}

// A click while recording: the template goes into the session's annotations (the frame is
// the newest recorded pair at the click's time).
void MainWindow::annotate_click(cv::Point2d px, bool raw_px) {
  auto* rec = record_ ? record_->recorder() : nullptr;
  if (!rec) return;
  hal::session::TemplateAnnotation t;
  t.eye = "left";
  t.x_px = px.x;
  t.y_px = px.y;
  t.width_px = t.height_px = live_->options().tracker.template_size;  // the size asked for (smaller near a border)
  t.label = raw_px ? "tool tip (raw left pixel)" : "tool tip (rectified left pixel)";
  rec->add_template(latest_pair_time_s_, t);
}

void MainWindow::on_left_view_clicked(QPointF px, Qt::MouseButton button) {
  if (button == Qt::LeftButton && surface_->wants_clicks()) {
    surface_->add_click(to_live_px(px));
    return;
  }
  if (button == Qt::RightButton) {
    live_->stop_tracking();
    tracking_->show_click_result(false, tr("tracking stopped"));
    return;
  }
  if (button != Qt::LeftButton) return;
  live_->request_click(cv::Point2d(px.x(), px.y()), -std::numeric_limits<double>::infinity(), !rectified_view());
  annotate_click(cv::Point2d(px.x(), px.y()), !rectified_view());
}

Status MainWindow::finish_live() {
  if (record_) (void)record_->stop_recording();
  if (player_) player_->stop();
  session_->stop_capturing();
  if (!live_ || live_finished_) return Status::success();
  live_finished_ = true;
  heartbeat_.stop();
  return live_->finish();
}

LiveDisplayStats MainWindow::display_stats() const {
  LiveDisplayStats s;
  s.right_eye_from_timestamp = eye_from_timestamp_ms_.stats();
  s.right_eye_from_pipeline = eye_from_pipeline_ms_.stats();
  s.gui_stall = gui_stall_ms_.stats();
  s.frames_shown = frames_shown_;
  s.frames_coalesced = live_ ? live_->stats().frames_not_taken : 0;
  return s;
}

void MainWindow::show_latest_live_frame() {
  // The pipeline's mailbox holds only the newest frame: a GUI that fell behind skips to it.
  auto frame = live_->take_latest_frame();
  if (!frame) return;
  shown_frame_ = std::move(frame);
  ++frames_shown_;
  if (right_eye_->isVisible() && !shown_frame_->right_eye_bgr.empty()) {
    const auto& sf = surface_snapshot_;
    if (sf && sf->tracking && sf->rectified && shown_frame_->rectified && std::isfinite(sf->disparity_px)) {
      // The surface's map and templates, moved to the right eye by their disparity.
      shown_frame_->right_eye_bgr.copyTo(surface_eye_);
      pipeline::draw_surface_overlay(surface_eye_, *sf, -sf->disparity_px, false);
      right_eye_->show_composed(surface_eye_, shown_frame_->time_s);
    } else {
      right_eye_->show_composed(shown_frame_->right_eye_bgr, shown_frame_->time_s);
    }
  }
  if (rectified_view() && shown_frame_->rectified) {
    hal::StereoPair shown;
    shown.index = shown_frame_->pair_index;
    shown.left.image = shown_frame_->left_bgr;
    shown.right.image = shown_frame_->right_bgr;
    shown.left.index = shown_frame_->left_frame;
    shown.left.time_s = shown.right.time_s = shown_frame_->time_s;
    shown.right.index = shown_frame_->left_frame;
    draw_view_map(shown, true);
    draw_surface(shown, true);
    video_->show_pair(shown);
  }
  tracking_->show_frame(shown_frame_);
  update_tool_markers(*shown_frame_);
}

std::optional<QPointF> MainWindow::to_view_px(cv::Point2d p, int side) const {
  if (!std::isfinite(p.x) || !std::isfinite(p.y)) return std::nullopt;
  // Rectified views, or no calibration (then nothing is tracked: the pipeline refuses clicks).
  if (rectified_view() || !rectifier_) return QPointF(p.x, p.y);
  const auto raw = rectifier_->raw_points(side, {cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y))});
  if (raw.empty()) return std::nullopt;
  return QPointF(raw[0].x, raw[0].y);
}

void MainWindow::update_tool_markers(const pipeline::LiveFrame& f) {
  const auto& t = f.tool;
  const bool surface_busy = surface_->owns_view() || (surface_snapshot_ && surface_snapshot_->tracking);
  if (t.state == pipeline::ToolState::idle && surface_busy) {  // the view belongs to the surface templates
    video_->eye(hal::SourceId::Left)->set_tool_marker(std::nullopt);
    video_->eye(hal::SourceId::Right)->set_tool_marker(std::nullopt);
    return;
  }
  if (t.state == pipeline::ToolState::idle) {
    // The one thing a new user has to know, where they look.
    ToolMarker hint;
    hint.colour = QColor(230, 230, 230);
    hint.label = tr("click the tool tip to track it");
    video_->eye(hal::SourceId::Left)->set_tool_marker(hint);
    video_->eye(hal::SourceId::Right)->set_tool_marker(std::nullopt);
    return;
  }
  for (int side = 0; side < 2; ++side) {
    ToolMarker m;
    m.box_side_px = t.box_side_px;
    m.rotation_deg = t.rotation_deg;
    if (t.state == pipeline::ToolState::lost) {
      m.colour = QColor(230, 40, 40);
      m.label = tr("TOOL LOST (%1)").arg(tracking::to_string(t.reason));
    } else {
      m.tip_px = to_view_px(side == 0 ? t.left_px : t.right_px, side);
      m.colour = t.state == pipeline::ToolState::ok ? QColor(60, 220, 60) : QColor(255, 170, 0);
      m.label = t.state == pipeline::ToolState::ok ? tr("tracking") : tr("REACQUIRED");
    }
    video_->eye(side == 0 ? hal::SourceId::Left : hal::SourceId::Right)->set_tool_marker(m);
  }
}

void MainWindow::build_menus() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(tr("&Open session..."), this, [this] {
    const QString dir = QFileDialog::getExistingDirectory(this, tr("Open a session folder"));
    if (dir.isEmpty()) return;
    if (Status st = open_session(dir); !st) error_label_->setText(QString::fromStdString(st.error()));
  }, QKeySequence::Open);
  file->addAction(tr("&Close session"), this, &MainWindow::close_session);
  file->addSeparator();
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
  capture->addSeparator();
  capture->addAction(tr("&Devices..."), this, &MainWindow::open_device_dialog);
  QMenu* tools = menuBar()->addMenu(tr("&Tools"));
  tools->addAction(tr("Stereo &calibration..."), this, &MainWindow::open_calibration);
  tools->addAction(tr("&Add current pair to calibration"), this, &MainWindow::add_pair_to_calibration,
                   QKeySequence(Qt::Key_F5));
  QMenu* view = menuBar()->addMenu(tr("&View"));
  QAction* eye = right_eye_action_ = view->addAction(tr("&Right-eye output"));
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
  connect(rectify_action_, &QAction::toggled, this, &MainWindow::redraw_views);
  connect(show_map_action_, &QAction::toggled, this, &MainWindow::redraw_views);
}

void MainWindow::open_device_dialog() {
  if (!device_dialog_) {
    device_dialog_ = new DeviceDialog(options_.device_syscalls, options_.selection.camera_left,
                                      options_.selection.camera_right, this);
    connect(device_dialog_, &DeviceDialog::devicesChosen, this, [this](const QString& l, const QString& r) {
      if (Status s = use_devices(l.toStdString(), r.toStdString()); !s) device_dialog_->set_error(QString::fromStdString(s.error()));
      else device_dialog_->accept();
    });
  } else {
    device_dialog_->refresh();
  }
  device_dialog_->show();
  device_dialog_->raise();
}

Status MainWindow::use_devices(const std::string& camera_left, const std::string& camera_right) {
  acquisition::DeviceSelection sel = options_.selection;
  sel.camera_left = camera_left;
  sel.camera_right = camera_right;
  for (const auto* name : {&camera_left, &camera_right}) {
    auto n = acquisition::parse_camera_name(*name);
    if (n && n->kind == acquisition::DeviceKind::Session)
      return Status::failure("a session folder is opened with File > Open session..., not as a camera");
  }
  auto devices = acquisition::make_rig_devices(sel, clock_);
  if (!devices) return Status::failure(devices.error());
  if (record_->recording()) (void)record_->stop_recording();
  close_session();
  session_->stop_capturing();
  const auto metadata = pipeline::recording_metadata(sel, *devices);
  if (Status s = session_->replace_devices(std::move(devices->devices)); !s) return s;
  rig_ = std::move(*devices);
  options_.selection = sel;
  record_->set_metadata(metadata);
  source_label_->setText(QString::fromStdString(rig_.description));
  error_label_->clear();
  // The new cameras may have another size: check the calibration against their first pair.
  calibration_checked_ = false;
  rectifier_.reset();
  latest_pair_.reset();
  last_shown_pair_.reset();
  live_->restart_stream();
  session_->start_capturing();
  return Status::success();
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


void MainWindow::on_pair(const hal::StereoPair& pair) {
  // Coalesce: if the GUI fell behind, only the newest pair is converted and drawn.
  latest_pair_ = pair;
  latest_pair_time_s_ = std::max(pair.left.time_s, pair.right.time_s);
  if (pair_scheduled_) return;
  pair_scheduled_ = true;
  QTimer::singleShot(0, this, &MainWindow::show_latest_pair);
}

void MainWindow::show_latest_pair() {
  pair_scheduled_ = false;
  if (!latest_pair_) return;
  if (!calibration_checked_ && !latest_pair_->left.image.empty()) check_calibration_against(latest_pair_->left.image.size());
  if (rectified_view() && live_frames_flowing()) {
    // The pipeline's rectified frames are on the views (show_latest_live_frame): the very
    // images it tracked on, not a second remap on the GUI thread.
    last_shown_pair_ = std::move(latest_pair_);  // raw, for calibration
    latest_pair_.reset();
    return;
  }
  hal::StereoPair shown = *latest_pair_;  // cv::Mat headers: no pixel copy
  const bool rectified = rectified_view() && rectifier_->rectify(shown.left.image, shown.right.image, rect_left_, rect_right_);
  if (rectified) {
    shown.left.image = rect_left_;
    shown.right.image = rect_right_;
  }
  draw_view_map(shown, rectified || !rectifier_);
  draw_surface(shown, rectified || !rectifier_);
  video_->show_pair(shown);
  last_shown_pair_ = std::move(latest_pair_);  // raw, for calibration
  latest_pair_.reset();
}

bool MainWindow::rectified_view() const { return rectify_action_->isChecked() && rectifier_.has_value(); }

bool MainWindow::live_frame_recent() const {
  return shown_frame_ && clock_->now_s() - shown_frame_->processed_s < kLiveStaleAfterS;
}

bool MainWindow::live_frames_flowing() const { return live_frame_recent() && shown_frame_->rectified; }

void MainWindow::draw_view_map(hal::StereoPair& shown, bool map_coordinates) {
  // The map is in the (rectified) left image's pixels: drawn only on views in those pixels
  // (a raw view of a distorting endoscope would put it in the wrong place).
  if (!map_coordinates || !show_map_action_->isChecked() || !view_map_.has_map() || shown.right.image.empty()) return;
  if (shown.right.image.channels() == 1) cv::cvtColor(shown.right.image, view_right_, cv::COLOR_GRAY2BGR);
  else shown.right.image.copyTo(view_right_);
  view_map_.draw_map(view_right_);
  shown.right.image = view_right_;
}

void MainWindow::redraw_views() {
  if (last_shown_pair_ && !latest_pair_) {
    latest_pair_ = last_shown_pair_;
    show_latest_pair();
  }
}

void MainWindow::start_surface_pipeline() {
  live_surface_ = std::make_unique<pipeline::LiveSurface>();
  pipeline::LiveSurface* ls = live_surface_.get();
  // Direct: the pipeline's tracking worker hands every processed frame over (it only queues).
  connect(live_.get(), &pipeline::LivePipeline::frameReady, ls,
          [ls](std::shared_ptr<const pipeline::LiveFrame> f) { ls->submit_frame(f); }, Qt::DirectConnection);
  connect(ls, &pipeline::LiveSurface::snapshotAvailable, this, &MainWindow::show_latest_surface, Qt::QueuedConnection);
  connect(ls, &pipeline::LiveSurface::startFinished, this, [this](bool ok, const QString& msg) {
    surface_->show_start_result(ok, msg);
    statusBar()->showMessage(msg, 8000);
  }, Qt::QueuedConnection);
  connect(surface_, &SurfacePanel::startRequested, this, &MainWindow::start_surface);
  connect(surface_, &SurfacePanel::stopRequested, this, [this] { live_surface_->stop(); });
  connect(surface_, &SurfacePanel::pendingChanged, this, &MainWindow::redraw_views);
  // Templates are placed in the pixels the tracker sees: rectified ones when a calibration fits.
  auto prefer_rectified = [this](bool on) {
    if (on && rectify_action_->isEnabled()) rectify_action_->setChecked(true);
  };
  connect(surface_->place_button(), &QPushButton::toggled, this, prefer_rectified);
  connect(surface_->region_button(), &QPushButton::toggled, this, prefer_rectified);
}

void MainWindow::start_surface() {
  auto request = surface_->request();
  if (!request) {
    surface_->show_start_result(false, QString::fromStdString(request.error()));
    return;
  }
  if (!live_frame_recent()) {
    surface_->show_start_result(false, tr("no live frames: start capturing (or play the replay) first"));
    return;
  }
  const auto clicks = request->clicks;
  if (Status st = live_surface_->start(std::move(*request)); !st) {
    surface_->show_start_result(false, QString::fromStdString(st.error()));
    return;
  }
  if (auto* rec = record_ ? record_->recorder() : nullptr) {  // the templates go into the session's annotations
    for (std::size_t i = 0; i < clicks.size(); ++i) {
      hal::session::TemplateAnnotation t;
      t.eye = "left";
      t.x_px = clicks[i].x;
      t.y_px = clicks[i].y;
      t.width_px = t.height_px = live_surface_->options().tracker.template_size_px;
      t.label = "surface template " + std::to_string(i) +
                (shown_frame_ && shown_frame_->rectified ? " (rectified left pixel)" : " (raw left pixel)");
      rec->add_template(latest_pair_time_s_, t);
    }
  }
}

void MainWindow::show_latest_surface() {
  auto snap = live_surface_->take_latest();
  if (!snap) return;
  surface_snapshot_ = snap;
  surface_->show_snapshot(snap);
}

cv::Point2d MainWindow::to_live_px(QPointF view_px) const {
  const cv::Point2d p(view_px.x(), view_px.y());
  // The live frames are rectified whenever a rectifier exists; a raw view's click is mapped.
  if (!rectifier_ || rectified_view()) return p;
  const auto r = rectifier_->rectify_points(0, {cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y))});
  return r.empty() ? p : cv::Point2d(r[0].x, r[0].y);
}

void MainWindow::draw_surface(hal::StereoPair& shown, bool live_pixels) {
  const auto& sf = surface_snapshot_;
  const bool tracking = sf && sf->tracking;
  const bool pending = !surface_->pending_clicks().empty() || surface_->pending_region();
  // Drawn only on views in the tracker's pixels (a raw view of a distorting endoscope would
  // put them in the wrong place).
  if (!live_pixels || (!tracking && !pending) || shown.left.image.empty()) return;
  if (shown.left.image.channels() == 1) cv::cvtColor(shown.left.image, surface_left_, cv::COLOR_GRAY2BGR);
  else shown.left.image.copyTo(surface_left_);
  if (tracking) pipeline::draw_surface_overlay(surface_left_, *sf, 0.0, true);
  draw_pending_surface(surface_left_, surface_->pending_clicks(), surface_->pending_region(),
                       live_surface_->options().tracker.template_size_px);
  shown.left.image = surface_left_;
  if (tracking && sf->rectified && std::isfinite(sf->disparity_px) && !shown.right.image.empty()) {
    if (shown.right.image.channels() == 1) cv::cvtColor(shown.right.image, surface_right_, cv::COLOR_GRAY2BGR);
    else shown.right.image.copyTo(surface_right_);
    pipeline::draw_surface_overlay(surface_right_, *sf, -sf->disparity_px, false);
    shown.right.image = surface_right_;
  }
}

void MainWindow::show_analysed_map_on_view() {
  const auto& m = palpation_->published_map();
  if (m) view_map_.set_map(m->left, m->mean_disparity_px, ++view_map_key_);
  else view_map_.clear_map();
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
  // The force is drawn into the composed frame (its own banner is off). Stale when the camera
  // stalls, and also when the pipeline stops delivering frames.
  right_eye_->set_stale(video_->eye(hal::SourceId::Right)->feed_state() != FeedState::Live || !live_frame_recent());
}

}  // namespace palpation::gui

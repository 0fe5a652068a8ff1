#pragma once
// The workstation window: control bar (Start/Stop Capturing, thread states, counters) on
// top, the left/right live views, the force panel below; the right-eye output as a separate
// frameless window. Owns the CaptureSession; panels only see its signals (queued to the GUI
// thread) and poll its counters.

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <acquisition/session_player.h>
#include <hal/v4l2_syscalls.h>
#include <core/clock.h>
#include <tracking/calibration.h>
#include <tracking/rectifier.h>

#include "gui/palpation_panel.h"

#include <pipeline/live_pipeline.h>
#include <pipeline/live_surface.h>
#include <pipeline/right_eye_composer.h>

#include <QMainWindow>
#include <QTimer>

#include <limits>
#include <memory>
#include <optional>
#include <string>

class QAction;
class QLabel;

namespace palpation::gui {

class CalibrationDialog;
class ControlBar;
class DeviceDialog;
class ForcePanel;
class LivePalpationPanel;
class RecordPanel;
class ReplayPanel;
class SurfacePanel;
class TrackingPanel;
class RightEyeOutput;
class VideoPanel;

struct MainWindowOptions {
  bool autostart = true;        // Start Capturing as soon as the window exists
  double target_force_n = 8.0;
  int right_eye_screen = -1;    // >= 0: right-eye output full screen there
  std::string calibration_file;  // active stereo calibration (raw/rectified toggle); empty: none
  std::optional<int> focus;      // focus setting picked from a calibration set
  bool rectified = false;        // start with rectified views (if the calibration fits the cameras)
  bool show_stiffness_map = false;  // overlay the stiffness map on the right view
  double safety_max_n = 12.0;       // the right-eye force cue turns red at or above it
  bool show_right_eye_window = false;  // without a right-eye screen: open the right-eye output as a window
  bool measure_gui = false;         // measure the GUI thread's stalls (a 5 ms heartbeat) for --print-stats
  std::string live_out;             // the live pipeline's files go here on exit (empty: none)
  acquisition::DeviceSelection selection;  // the device names (what a recording writes into session.json)
  std::string record_folder;        // Record puts sessions into record_folder/NAME (empty: ./sessions)
  std::string open_session;         // --open-session DIR: open this recording for replay on launch
  std::shared_ptr<hal::V4l2Syscalls> device_syscalls;  // where Capture > Devices... looks (null: the real system calls)
};

// Frame-to-screen and GUI-thread figures of the live loop (--print-stats).
struct LiveDisplayStats {
  pipeline::LatencyStats right_eye_from_timestamp;  // pair timestamp -> right-eye frame painted
  pipeline::LatencyStats right_eye_from_pipeline;   // pipeline got the pair -> right-eye frame painted
  pipeline::LatencyStats gui_stall;                 // lateness of a 5 ms heartbeat on the GUI thread
  std::int64_t frames_shown = 0, frames_coalesced = 0;
};

class MainWindow final : public QMainWindow {
  Q_OBJECT

 public:
  MainWindow(acquisition::RigDevices devices, std::shared_ptr<const Clock> clock, MainWindowOptions options = {},
             QWidget* parent = nullptr);
  ~MainWindow() override;

  acquisition::CaptureSession& session() { return *session_; }
  VideoPanel* video_panel() const { return video_; }
  ForcePanel* force_panel() const { return force_; }
  ControlBar* control_bar() const { return controls_; }
  RightEyeOutput* right_eye_output() const { return right_eye_; }
  PalpationPanel* palpation_panel() const { return palpation_; }
  LivePalpationPanel* live_palpation_panel() const { return live_palpation_; }
  TrackingPanel* tracking_panel() const { return tracking_; }
  RecordPanel* record_panel() const { return record_; }
  ReplayPanel* replay_panel() const { return replay_; }
  SurfacePanel* surface_panel() const { return surface_; }
  pipeline::LiveSurface& live_surface() { return *live_surface_; }
  // The newest surface snapshot the views show (null before the first).
  std::shared_ptr<const pipeline::SurfaceSnapshot> surface_snapshot() const { return surface_snapshot_; }
  // File > Open session...: stops capturing (and recording) and replays DIR through the
  // views and the live pipeline, paused on its first frame; the one-line error.
  Status open_session(const QString& dir);
  void close_session();
  acquisition::SessionPlayer* player() const { return player_.get(); }
  pipeline::LivePipeline& live_pipeline() { return *live_; }
  // What a left click at rectified-left pixel `px` does, on the first pair at or after at_time_s.
  void click_rectified(QPointF px, double at_time_s);
  // Stops capturing and the live pipeline, writes --live-out; the one-line error if it failed.
  Status finish_live();
  LiveDisplayStats display_stats() const;
  // The last live frame shown (null before the first).
  std::shared_ptr<const pipeline::LiveFrame> last_live_frame() const { return shown_frame_; }
  QAction* rectify_action() const { return rectify_action_; }
  QAction* show_map_action() const { return show_map_action_; }
  // Empty while the active calibration fits the cameras, else the one-line reason.
  QString calibration_error() const { return calibration_error_; }
  // Capture > Devices...: stops capturing (and recording), builds the devices `selection` names
  // (the simulated-rig options stay), puts them into the capture session and starts capturing
  // again; on failure the old devices stay and the one-line error is returned.
  Status use_devices(const std::string& camera_left, const std::string& camera_right);
  void open_device_dialog();
  DeviceDialog* device_dialog() const { return device_dialog_; }
  // The device names in use.
  const acquisition::DeviceSelection& selection() const { return options_.selection; }
  // The simulated rig when running on it (ground truth for overlays/tests), else null.
  std::shared_ptr<const hal::sim::SimRig> sim_rig() const { return rig_.sim_rig; }

 private:
  void on_pair(const hal::StereoPair& pair);
  void show_latest_pair();
  void on_device_status(acquisition::CaptureThread thread, const QString& message);
  void update_right_eye();
  void build_menus();
  void load_calibration();
  void check_calibration_against(cv::Size camera_size);
  void set_calibration_error(const QString& message);
  void start_live_pipeline();
  void show_latest_live_frame();
  void on_left_view_clicked(QPointF image_px, Qt::MouseButton button);
  std::optional<QPointF> to_view_px(cv::Point2d rectified_px, int side) const;
  void update_tool_markers(const pipeline::LiveFrame& frame);
  bool rectified_view() const;       // the views show rectified frames
  bool live_frame_recent() const;    // the pipeline delivered a frame within kLiveStaleAfterS
  bool live_frames_flowing() const;  // ... and it was rectified
  void show_analysed_map_on_view();  // the palpation panel's map (an analysed session) on the right view
  void draw_view_map(hal::StereoPair& shown, bool map_coordinates);
  void start_surface_pipeline();
  void start_surface();
  void show_latest_surface();
  // Surface templates, windows and map on the views; live_pixels: the views show the live
  // frames' pixels (rectified when a calibration fits, else raw).
  void draw_surface(hal::StereoPair& shown, bool live_pixels);
  cv::Point2d to_live_px(QPointF view_px) const;  // a left-view pixel in the live frames' pixels
  void redraw_views();

  std::shared_ptr<const Clock> clock_;
  MainWindowOptions options_;
  acquisition::RigDevices rig_;  // the shared rig/timeline; the devices themselves move into the session
  std::unique_ptr<acquisition::CaptureSession> session_;
  VideoPanel* video_ = nullptr;
  ForcePanel* force_ = nullptr;
  ControlBar* controls_ = nullptr;
  RightEyeOutput* right_eye_ = nullptr;
  QLabel* source_label_ = nullptr;
  QLabel* error_label_ = nullptr;
  void open_calibration();
  void add_pair_to_calibration();

  std::optional<hal::StereoPair> latest_pair_;
  std::optional<hal::StereoPair> last_shown_pair_;
  CalibrationDialog* calibration_ = nullptr;  // created on first use
  DeviceDialog* device_dialog_ = nullptr;     // created on first use
  bool pair_scheduled_ = false;
  QTimer right_eye_timer_;

  PalpationPanel* palpation_ = nullptr;
  pipeline::RightEyeComposer view_map_;  // main window's right view (map only)
  std::int64_t view_map_key_ = 0;
  static constexpr double kLiveStaleAfterS = 0.3;
  QAction* rectify_action_ = nullptr;
  QAction* show_map_action_ = nullptr;
  QAction* right_eye_action_ = nullptr;
  std::optional<tracking::StereoCalibration> active_calibration_;
  std::optional<tracking::StereoRectifier> rectifier_;  // built once the camera size is known
  bool calibration_checked_ = false;
  QString calibration_error_;
  cv::Mat rect_left_, rect_right_, view_right_;  // reused per frame

  std::unique_ptr<pipeline::LivePipeline> live_;
  TrackingPanel* tracking_ = nullptr;
  LivePalpationPanel* live_palpation_ = nullptr;
  std::shared_ptr<const pipeline::LiveFrame> shown_frame_;
  bool live_points_seen_ = false;
  pipeline::LatencyWindow eye_from_timestamp_ms_, eye_from_pipeline_ms_, gui_stall_ms_;
  std::int64_t frames_shown_ = 0;
  QTimer heartbeat_;
  double heartbeat_last_s_ = -1.0;
  double last_painted_time_s_ = std::numeric_limits<double>::quiet_NaN();
  bool live_finished_ = false;

  SurfacePanel* surface_ = nullptr;
  std::unique_ptr<pipeline::LiveSurface> live_surface_;  // fed by live_'s frames; finished after it
  std::shared_ptr<const pipeline::SurfaceSnapshot> surface_snapshot_;
  cv::Mat surface_left_, surface_right_, surface_eye_;  // reused per frame

  RecordPanel* record_ = nullptr;
  ReplayPanel* replay_ = nullptr;
  std::unique_ptr<acquisition::SessionPlayer> player_;
  std::size_t annotated_points_ = 0;
  double latest_pair_time_s_ = 0.0;  // session clock of the newest pair (annotation frames)  // palpated points already handed to the recorder
  void annotate_click(cv::Point2d px, bool raw_px);
};

}  // namespace palpation::gui

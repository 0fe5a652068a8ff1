#pragma once
// The workstation window: control bar (Start/Stop Capturing, thread states, counters) on
// top, the left/right live views, the force panel below; the right-eye output as a separate
// frameless window. Owns the CaptureSession; panels only see its signals (queued to the GUI
// thread) and poll its counters.

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <core/clock.h>
#include <tracking/calibration.h>
#include <tracking/rectifier.h>

#include "gui/palpation_panel.h"

#include <QMainWindow>
#include <QTimer>

#include <memory>
#include <optional>
#include <string>

class QAction;
class QLabel;

namespace palpation::gui {

class CalibrationDialog;
class ControlBar;
class ForcePanel;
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
  QAction* rectify_action() const { return rectify_action_; }
  QAction* show_map_action() const { return show_map_action_; }
  // Empty while the active calibration fits the cameras, else the one-line reason.
  QString calibration_error() const { return calibration_error_; }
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
  void draw_right_eye(cv::Mat& right_bgr);
  void set_calibration_error(const QString& message);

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
  bool pair_scheduled_ = false;
  QTimer right_eye_timer_;

  PalpationPanel* palpation_ = nullptr;
  RightEyeStiffnessOverlay eye_overlay_;   // right-eye output (map + force cue)
  RightEyeStiffnessOverlay view_overlay_;  // main window's right view (map only)
  QAction* rectify_action_ = nullptr;
  QAction* show_map_action_ = nullptr;
  std::optional<tracking::StereoCalibration> active_calibration_;
  std::optional<tracking::StereoRectifier> rectifier_;  // built once the camera size is known
  bool calibration_checked_ = false;
  QString calibration_error_;
  cv::Mat rect_left_, rect_right_, view_right_;  // reused per frame
};

}  // namespace palpation::gui

#pragma once
// The right-eye output to the surgeon's console (design.md "Interfaces"): a frameless window,
// full screen on a chosen screen (the DVI output), showing the processed right frame with
// the live force value and the target cue. An overlay step (the stiffness map and force cue,
// gui/palpation_panel.h) is plugged in as a frame processor.

#include <core/result.h>
#include <hal/types.h>

#include <QImage>
#include <QWidget>

#include <functional>
#include <optional>

namespace palpation::gui {

class RightEyeOutput final : public QWidget {
  Q_OBJECT

 public:
  // Draws onto a copy of the right frame (BGR) before it is shown.
  using FrameProcessor = std::function<void(cv::Mat& right_bgr, const hal::StereoPair& pair)>;

  explicit RightEyeOutput(QWidget* parent = nullptr);

  void set_frame_processor(FrameProcessor processor) { processor_ = std::move(processor); }
  // Called at the end of each paint with the time (session clock) of the frame painted, so
  // the owner can measure frame-to-screen latency.
  void set_paint_observer(std::function<void(double frame_time_s)> observer) { paint_observer_ = std::move(observer); }
  // Off when the frame processor draws the force cue itself (one force display, not two).
  void set_force_banner(bool on) {
    force_banner_ = on;
    update();
  }
  // Full screen on screen `index` of QGuiApplication::screens(); an error names the range.
  Status show_on_screen(int index);
  const QImage& image() const { return image_; }

 public slots:
  void show_pair(const palpation::hal::StereoPair& pair);
  // An already composed frame (the live pipeline's right-eye frame): shown as it is.
  void show_composed(const cv::Mat& bgr, double frame_time_s);
  void set_force(const std::optional<palpation::hal::ForceSample>& force, double target_n);
  void set_stale(bool stale) {
    stale_ = stale;
    update();
  }

 protected:
  void paintEvent(QPaintEvent* event) override;
  void keyPressEvent(QKeyEvent* event) override;

 private:
  FrameProcessor processor_;
  std::function<void(double)> paint_observer_;
  double frame_time_s_ = 0.0;
  QImage image_;
  QString force_text_ = QStringLiteral("--");
  double force_n_ = 0.0;
  bool force_valid_ = false;
  double target_n_ = 8.0;
  bool stale_ = false;
  bool force_banner_ = true;
};

}  // namespace palpation::gui

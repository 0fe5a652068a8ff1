#pragma once
// Tracking panel (docs/gui.md): the tool tracker's state (idle / ok / lost with the reason /
// reacquired), the answer to the last click, live X, Y, Z and the indentation depth, and a
// scrolling depth plot beside the force plot. Fed from the live pipeline's frames.

#include <pipeline/live_pipeline.h>

#include <QWidget>

#include <deque>
#include <memory>

class QLabel;

namespace palpation::gui {

// Scrolling plot of the live indentation depth (mm) over the last window_s seconds; gaps
// where there is no depth (out of contact, lost track).
class DepthPlot final : public QWidget {
  Q_OBJECT

 public:
  explicit DepthPlot(QWidget* parent = nullptr);
  void add(double time_s, double depth_mm);
  std::size_t point_count() const { return points_.size(); }
  QSize sizeHint() const override { return {300, 160}; }

 protected:
  void paintEvent(QPaintEvent* event) override;

 private:
  struct Point {
    double time_s;
    double depth_mm;
  };
  std::deque<Point> points_;
  double window_s_ = 10.0;
};

class TrackingPanel final : public QWidget {
  Q_OBJECT

 public:
  explicit TrackingPanel(QWidget* parent = nullptr);
  QString state_text() const;
  QString position_text() const;
  QString click_text() const;
  DepthPlot* depth_plot() const { return plot_; }

 public slots:
  void show_frame(const std::shared_ptr<const palpation::pipeline::LiveFrame>& frame);
  void show_click_result(bool started, const QString& message);

 private:
  QLabel* state_ = nullptr;
  QLabel* position_ = nullptr;
  QLabel* click_ = nullptr;
  DepthPlot* plot_ = nullptr;
  pipeline::ToolState last_state_ = pipeline::ToolState::idle;
  tracking::LossReason last_reason_ = tracking::LossReason::none;
};

}  // namespace palpation::gui

#pragma once
// Surface panel (docs/gui.md, thesis chapter 3): lung-surface templates placed with clicks on
// the left view (and optionally a scan region, two corner clicks, whose lattice adds
// templates), Start / Stop / Clear, the tracker's state, the pairs' lateral strain now, their
// swing and rank (most damped first), the strain plot and the "palpate here" region of the
// strain-damping map. Fed from pipeline::LiveSurface's snapshots; the main window draws the
// templates, windows and map on the views and the right-eye output.

#include <pipeline/live_surface.h>

#include <QWidget>

#include <memory>
#include <optional>
#include <vector>

class QLabel;
class QLineEdit;
class QPushButton;
class QTableWidget;

namespace palpation::gui {

// Scrolling plot of the pairs' lateral strain (eq. 3.18, %) over the snapshot's plot window;
// a gap where a template was lost.
class StrainPlot final : public QWidget {
  Q_OBJECT

 public:
  explicit StrainPlot(QWidget* parent = nullptr);
  void set_series(const std::vector<std::vector<pipeline::StrainPoint>>& series, const std::vector<QString>& labels);
  std::size_t point_count() const;  // finite points plotted
  QSize sizeHint() const override { return {320, 150}; }

 protected:
  void paintEvent(QPaintEvent* event) override;

 private:
  std::vector<std::vector<pipeline::StrainPoint>> series_;
  std::vector<QString> labels_;
};

class SurfacePanel final : public QWidget {
  Q_OBJECT

 public:
  enum class ClickMode { none, templates, region_first_corner, region_second_corner };

  explicit SurfacePanel(QWidget* parent = nullptr);

  // Whether a left click on the left view belongs to this panel (placing templates or a corner).
  bool wants_clicks() const { return mode_ != ClickMode::none; }
  // Whether the left view belongs to the surface templates: placing them, a start on its way,
  // or tracking (the tool-tip hint is not drawn over them).
  bool owns_view() const { return wants_clicks() || starting_ || tracking_; }
  ClickMode click_mode() const { return mode_; }
  // A left click, in the live frames' left pixels (rectified when they are).
  void add_click(cv::Point2d px);
  const std::vector<cv::Point2d>& pending_clicks() const { return clicks_; }
  const std::optional<cv::Rect2d>& pending_region() const { return region_; }
  // What Start asks for; the one-line error when the pairs text is wrong.
  Result<pipeline::SurfaceRequest> request() const;

  QString state_text() const;
  QString message_text() const;
  QString stiff_region_text() const;
  int pair_row_count() const;
  QString pair_cell(int row, int column) const;  // columns: pair, strain %, swing p-p %, rank
  StrainPlot* strain_plot() const { return plot_; }
  QPushButton* place_button() const { return place_; }
  QPushButton* region_button() const { return region_button_; }
  QPushButton* start_button() const { return start_; }
  QPushButton* stop_button() const { return stop_; }
  QLineEdit* pairs_edit() const { return pairs_; }
  const std::shared_ptr<const pipeline::SurfaceSnapshot>& snapshot() const { return snapshot_; }

 public slots:
  void show_snapshot(const std::shared_ptr<const palpation::pipeline::SurfaceSnapshot>& snapshot);
  void show_start_result(bool started, const QString& message);
  void clear();

 signals:
  void startRequested();   // read request()
  void stopRequested();
  void pendingChanged();   // the clicks or the region changed: redraw them

 private:
  void set_mode(ClickMode mode);
  void update_buttons();

  ClickMode mode_ = ClickMode::none;
  std::vector<cv::Point2d> clicks_;
  std::optional<cv::Point2d> corner_;
  std::optional<cv::Rect2d> region_;
  bool tracking_ = false;
  bool starting_ = false;  // Start pressed, its answer not yet shown

  QPushButton* place_ = nullptr;
  QPushButton* region_button_ = nullptr;
  QPushButton* start_ = nullptr;
  QPushButton* stop_ = nullptr;
  QPushButton* clear_ = nullptr;
  QLineEdit* pairs_ = nullptr;
  QLabel* state_ = nullptr;
  QLabel* message_ = nullptr;
  QLabel* stiff_ = nullptr;
  QTableWidget* table_ = nullptr;
  StrainPlot* plot_ = nullptr;
  std::shared_ptr<const pipeline::SurfaceSnapshot> snapshot_;
};

// The pending (not yet started) clicks and region on a BGR image of the left view's pixels.
void draw_pending_surface(cv::Mat& bgr, const std::vector<cv::Point2d>& clicks, const std::optional<cv::Rect2d>& region,
                          int template_size_px);

}  // namespace palpation::gui

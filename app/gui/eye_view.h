#pragma once
// One live camera view: the frame scaled to the widget (aspect kept), a small overlay with
// the frame index and time, and a large marker whenever the picture is not live
// ("NO SIGNAL", "STALE 0.8 s", "STOPPED") so a frozen frame is never shown as current.

#include <QColor>
#include <QImage>
#include <QPointF>
#include <QString>
#include <QWidget>

#include <optional>

namespace palpation::gui {

enum class FeedState { NoSignal, Live, Stale, Stopped, Paused };  // Paused: a replay held on its frame

// The tracked tool on a view, in the shown image's pixels: the template box (side, rotation)
// and the tip, or only a status line (e.g. "TOOL LOST (low_score)") when there is no position.
struct ToolMarker {
  std::optional<QPointF> tip_px;
  double box_side_px = 64.0;
  double rotation_deg = 0.0;
  QColor colour = QColor(60, 220, 60);
  QString label;
};

class EyeView final : public QWidget {
  Q_OBJECT

 public:
  explicit EyeView(QString title, QWidget* parent = nullptr);

  void set_frame(const QImage& image, long long index, double time_s);
  void set_feed_state(FeedState state, double age_s = 0.0);
  void clear_frame();
  void set_tool_marker(std::optional<ToolMarker> marker);
  const std::optional<ToolMarker>& tool_marker() const { return marker_; }
  // Widget position -> pixel of the shown image (nullopt outside the picture or without one).
  std::optional<QPointF> image_pixel_at(QPointF widget_pos) const;
  // The inverse: where pixel image_px of the shown image is on the widget.
  QPointF widget_pos_of(QPointF image_px) const;

  const QImage& image() const { return image_; }
  FeedState feed_state() const { return state_; }
  QString marker_text() const;  // empty while live
  QSize sizeHint() const override { return {480, 360}; }

 signals:
  // A mouse press on the picture, in the shown image's pixels.
  void imageClicked(QPointF image_px, Qt::MouseButton button);

 protected:
  void paintEvent(QPaintEvent* event) override;
  void mousePressEvent(QMouseEvent* event) override;

 private:
  QString title_;
  QImage image_;
  long long index_ = -1;
  double time_s_ = 0.0;
  FeedState state_ = FeedState::NoSignal;
  double age_s_ = 0.0;
  std::optional<ToolMarker> marker_;
  QRect image_rect() const;  // where the picture is drawn (aspect kept, centred)
};

}  // namespace palpation::gui

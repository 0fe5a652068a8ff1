#include "gui/eye_view.h"

#include <QMouseEvent>
#include <QPainter>
#include <QTransform>

namespace palpation::gui {

EyeView::EyeView(QString title, QWidget* parent) : QWidget(parent), title_(std::move(title)) {
  setMinimumSize(240, 180);
  setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
  setAttribute(Qt::WA_OpaquePaintEvent);
}

void EyeView::set_frame(const QImage& image, long long index, double time_s) {
  image_ = image;
  index_ = index;
  time_s_ = time_s;
  update();
}

void EyeView::set_feed_state(FeedState state, double age_s) {
  if (state == state_ && (state != FeedState::Stale || std::abs(age_s - age_s_) < 0.05)) return;
  state_ = state;
  age_s_ = age_s;
  update();
}

void EyeView::clear_frame() {
  image_ = QImage();
  index_ = -1;
  update();
}

void EyeView::set_tool_marker(std::optional<ToolMarker> marker) {
  marker_ = std::move(marker);
  update();
}

QRect EyeView::image_rect() const {
  if (image_.isNull()) return rect();
  const QSize s = image_.size().scaled(size(), Qt::KeepAspectRatio);
  return QRect(QPoint((width() - s.width()) / 2, (height() - s.height()) / 2), s);
}

std::optional<QPointF> EyeView::image_pixel_at(QPointF pos) const {
  if (image_.isNull()) return std::nullopt;
  const QRect r = image_rect();
  if (!r.contains(pos.toPoint())) return std::nullopt;
  // Pixel centres at integers (OpenCV's convention): widget edge 0 is pixel -0.5.
  const double sx = static_cast<double>(image_.width()) / r.width();
  const double sy = static_cast<double>(image_.height()) / r.height();
  return QPointF((pos.x() - r.left()) * sx - 0.5, (pos.y() - r.top()) * sy - 0.5);
}

QPointF EyeView::widget_pos_of(QPointF px) const {
  const QRect r = image_rect();
  if (image_.isNull()) return QPointF(r.center());
  return QPointF(r.left() + (px.x() + 0.5) * r.width() / image_.width(), r.top() + (px.y() + 0.5) * r.height() / image_.height());
}

void EyeView::mousePressEvent(QMouseEvent* event) {
  // A mouse position names a widget pixel; its centre is half a pixel further.
  if (auto px = image_pixel_at(event->localPos() + QPointF(0.5, 0.5))) emit imageClicked(*px, event->button());
  else if (event->button() == Qt::RightButton) emit imageClicked(QPointF(-1, -1), event->button());
  QWidget::mousePressEvent(event);
}

QString EyeView::marker_text() const {
  switch (state_) {
    case FeedState::Live: return {};
    case FeedState::NoSignal: return QStringLiteral("NO SIGNAL");
    case FeedState::Stale: return QStringLiteral("STALE %1 s").arg(age_s_, 0, 'f', 1);
    case FeedState::Stopped: return QStringLiteral("STOPPED");
    case FeedState::Paused: return QStringLiteral("PAUSED");
  }
  return {};
}

void EyeView::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(24, 24, 28));
  const QRect target = image_rect();
  if (!image_.isNull()) {
    // Smooth filtering only when shrinking a lot: near 1:1 it costs CPU the grabbers need.
    p.setRenderHint(QPainter::SmoothPixmapTransform, target.width() * 2 < image_.width());
    p.drawImage(target, image_);
  }
  if (marker_ && !image_.isNull()) {
    const double sx = static_cast<double>(target.width()) / image_.width();
    const double sy = static_cast<double>(target.height()) / image_.height();
    p.save();
    p.setRenderHint(QPainter::Antialiasing, true);
    if (marker_->tip_px) {
      const QPointF c(target.left() + (marker_->tip_px->x() + 0.5) * sx, target.top() + (marker_->tip_px->y() + 0.5) * sy);
      p.setPen(QPen(marker_->colour, 1.5));
      p.translate(c);
      p.rotate(marker_->rotation_deg);  // image y points down: positive turns clockwise, as the tracker reports
      const double hw = 0.5 * marker_->box_side_px * sx, hh = 0.5 * marker_->box_side_px * sy;
      p.drawRect(QRectF(-hw, -hh, 2 * hw, 2 * hh));
      p.resetTransform();
      p.setPen(QPen(marker_->colour, 2.0));
      p.drawLine(c + QPointF(-7, 0), c + QPointF(7, 0));
      p.drawLine(c + QPointF(0, -7), c + QPointF(0, 7));
    }
    if (!marker_->label.isEmpty()) {
      QFont f = font();
      f.setBold(true);
      p.setFont(f);
      const QRect line(target.left(), target.bottom() - p.fontMetrics().height() - 10, target.width(),
                       p.fontMetrics().height() + 8);
      p.fillRect(line, QColor(0, 0, 0, 150));
      p.setPen(marker_->colour);
      p.drawText(line.adjusted(8, 0, -8, 0), Qt::AlignVCenter | Qt::AlignLeft, marker_->label);
    }
    p.restore();
  }
  // Title and frame index / time, top-left on a translucent strip.
  QFont small = font();
  small.setPointSizeF(small.pointSizeF() * 0.95);
  p.setFont(small);
  const QString info = index_ >= 0 ? QStringLiteral("%1   frame %2   t = %3 s").arg(title_).arg(index_).arg(time_s_, 0, 'f', 3)
                                   : title_;
  const QRect strip(target.left(), target.top(), target.width(), p.fontMetrics().height() + 8);
  p.fillRect(strip, QColor(0, 0, 0, 140));
  p.setPen(Qt::white);
  p.drawText(strip.adjusted(8, 0, -8, 0), Qt::AlignVCenter | Qt::AlignLeft, info);

  const QString marker = marker_text();
  if (marker.isEmpty()) return;
  if (!image_.isNull()) p.fillRect(target, QColor(0, 0, 0, 110));  // dim what is no longer current
  QFont big = font();
  big.setBold(true);
  big.setPointSizeF(std::max(14.0, target.height() / 12.0));
  p.setFont(big);
  const QRect box = p.fontMetrics().boundingRect(marker).adjusted(-18, -10, 18, 10);
  QRect banner(0, 0, box.width(), box.height());
  banner.moveCenter(target.center());
  const QColor colour = state_ == FeedState::Stopped ? QColor(90, 90, 100, 230) : QColor(200, 30, 30, 230);
  p.fillRect(banner, colour);
  p.setPen(Qt::white);
  p.drawText(banner, Qt::AlignCenter, marker);
}

}  // namespace palpation::gui

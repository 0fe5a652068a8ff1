#include "gui/tracking_panel.h"

#include <QHBoxLayout>
#include <QLabel>
#include <QPainter>
#include <QPainterPath>
#include <QVBoxLayout>

#include <cmath>

namespace palpation::gui {

DepthPlot::DepthPlot(QWidget* parent) : QWidget(parent) {
  setMinimumSize(220, 110);
  setAttribute(Qt::WA_OpaquePaintEvent);
}

void DepthPlot::add(double time_s, double depth_mm) {
  points_.push_back({time_s, depth_mm});
  while (!points_.empty() && points_.back().time_s - points_.front().time_s > window_s_) points_.pop_front();
  update();
}

void DepthPlot::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(250, 250, 250));
  const QRect plot = rect().adjusted(40, 8, -8, -20);
  p.setPen(QColor(200, 200, 200));
  p.drawRect(plot);
  double top = 5.0;  // mm, grows with the data so a deep press stays on the plot
  for (const auto& q : points_)
    if (std::isfinite(q.depth_mm)) top = std::max(top, std::ceil(q.depth_mm));
  p.setPen(QColor(90, 90, 90));
  p.drawText(QRect(0, plot.top() - 6, 36, 14), Qt::AlignRight, QStringLiteral("%1").arg(top, 0, 'f', 0));
  p.drawText(QRect(0, plot.bottom() - 8, 36, 14), Qt::AlignRight, QStringLiteral("0"));
  p.drawText(QRect(plot.left(), plot.bottom() + 2, plot.width(), 16), Qt::AlignCenter,
             tr("depth [mm], last 10 s"));
  if (points_.empty()) return;
  const double t1 = points_.back().time_s, t0 = t1 - window_s_;
  auto at = [&](const Point& q) {
    return QPointF(plot.left() + (q.time_s - t0) / window_s_ * plot.width(),
                   plot.bottom() - std::clamp(q.depth_mm / top, 0.0, 1.0) * plot.height());
  };
  QPainterPath path;
  bool open = false;
  for (const auto& q : points_) {
    if (!std::isfinite(q.depth_mm)) {
      open = false;
      continue;
    }
    if (!open) path.moveTo(at(q));
    else path.lineTo(at(q));
    open = true;
  }
  p.setRenderHint(QPainter::Antialiasing, true);
  p.setPen(QPen(QColor(30, 110, 200), 1.5));
  p.drawPath(path);
}

TrackingPanel::TrackingPanel(QWidget* parent) : QWidget(parent) {
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  auto* text = new QVBoxLayout;
  state_ = new QLabel(tr("Tool: not tracking - click the tool tip in the left view"), this);
  QFont big = state_->font();
  big.setBold(true);
  state_->setFont(big);
  position_ = new QLabel(tr("X -- Y -- Z -- mm   depth -- mm"), this);
  click_ = new QLabel(this);
  click_->setWordWrap(true);
  // Texts that change every frame must not re-lay out the window (their width is not a hint).
  for (QLabel* l : {state_, position_, click_}) l->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  auto* hint = new QLabel(tr("Left click: track there (again: re-initialise). Right click or Esc: stop."), this);
  hint->setStyleSheet("color: #666;");
  text->addWidget(state_);
  text->addWidget(position_);
  text->addWidget(click_);
  text->addWidget(hint);
  text->addStretch(1);
  layout->addLayout(text, 1);
  plot_ = new DepthPlot(this);
  layout->addWidget(plot_, 1);
}

QString TrackingPanel::state_text() const { return state_->text(); }
QString TrackingPanel::position_text() const { return position_->text(); }
QString TrackingPanel::click_text() const { return click_->text(); }

void TrackingPanel::show_frame(const std::shared_ptr<const pipeline::LiveFrame>& f) {
  if (!f) return;
  const auto& t = f->tool;
  // Restyled only when the state changes: setStyleSheet re-polishes the widget every call.
  if (t.state != last_state_ || t.reason != last_reason_) {
    last_state_ = t.state;
    last_reason_ = t.reason;
    switch (t.state) {
      case pipeline::ToolState::idle:
        state_->setText(tr("Tool: not tracking - click the tool tip in the left view"));
        state_->setStyleSheet("");
        break;
      case pipeline::ToolState::ok:
        state_->setText(tr("Tool: tracking (ok)"));
        state_->setStyleSheet("color: #2e7d32;");
        break;
      case pipeline::ToolState::reacquired:
        state_->setText(tr("Tool: reacquired"));
        state_->setStyleSheet("color: #ef6c00;");
        break;
      case pipeline::ToolState::lost:
        state_->setText(tr("Tool: LOST (%1) - searching").arg(tracking::to_string(t.reason)));
        state_->setStyleSheet("color: #c62828;");
        break;
    }
  }
  auto num = [](double v, int d) { return std::isfinite(v) ? QString::number(v, 'f', d) : QStringLiteral("--"); };
  position_->setText(tr("X %1  Y %2  Z %3 mm   depth %4 mm")
                         .arg(num(t.position_mm.x, 2), num(t.position_mm.y, 2), num(t.position_mm.z, 2),
                              num(t.depth_mm, 2)));
  if (t.state != pipeline::ToolState::idle) plot_->add(f->time_s, t.depth_mm);
}

void TrackingPanel::show_click_result(bool started, const QString& message) {
  click_->setText(message);
  click_->setStyleSheet(started ? "color: #2e7d32;" : "color: #c62828;");
}

}  // namespace palpation::gui

#include "gui/force_plot.h"

#include <QPainter>
#include <QPolygonF>

#include <algorithm>
#include <cmath>

namespace palpation::gui {

ForcePlot::ForcePlot(QWidget* parent) : QWidget(parent) {
  setMinimumSize(260, 140);
  setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Expanding);
}

void ForcePlot::add_samples(const std::vector<hal::ForceSample>& samples) {
  for (const auto& s : samples)
    samples_.push_back({s.time_s, static_cast<float>(s.f_n), s.force_valid && std::isfinite(s.f_n)});
  if (samples_.empty()) return;
  const double oldest_s = samples_.back().time_s - window_s_;
  while (!samples_.empty() && samples_.front().time_s < oldest_s) samples_.pop_front();
}

void ForcePlot::clear() {
  samples_.clear();
  update();
}

void ForcePlot::set_target_n(double target_n) {
  target_n_ = target_n;
  update();
}

void ForcePlot::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(250, 250, 252));
  const QFontMetrics fm = p.fontMetrics();
  const QRect plot = rect().adjusted(fm.horizontalAdvance("00 N") + 10, 8, -10, -(fm.height() + 8));
  const double y_max_n = std::max(12.0, std::ceil(target_n_ * 1.5 / 2.0) * 2.0);
  auto y_of = [&](double f_n) { return plot.bottom() - (f_n / y_max_n) * plot.height(); };

  // Grid: every 2 N (labelled every 4 N) and every second.
  p.setPen(QColor(225, 225, 232));
  for (double f = 0; f <= y_max_n + 1e-9; f += 2.0) p.drawLine(QPointF(plot.left(), y_of(f)), QPointF(plot.right(), y_of(f)));
  p.setPen(QColor(90, 90, 100));
  for (double f = 0; f <= y_max_n + 1e-9; f += 4.0)
    p.drawText(QRectF(0, y_of(f) - fm.height() / 2.0, plot.left() - 6, fm.height()), Qt::AlignRight | Qt::AlignVCenter,
               QStringLiteral("%1 N").arg(f, 0, 'f', 0));
  p.drawText(QRect(plot.left(), plot.bottom() + 4, plot.width(), fm.height()), Qt::AlignLeft,
             QStringLiteral("-%1 s").arg(window_s_, 0, 'f', 0));
  p.drawText(QRect(plot.left(), plot.bottom() + 4, plot.width(), fm.height()), Qt::AlignRight, tr("now"));
  p.setPen(QColor(180, 180, 190));
  p.drawRect(plot);

  // Target force and its +/- 1 N band (thesis 2.6: operator error about 1 N).
  p.fillRect(QRectF(plot.left(), y_of(target_n_ + 1.0), plot.width(), y_of(target_n_ - 1.0) - y_of(target_n_ + 1.0)),
             QColor(60, 170, 90, 40));
  p.setPen(QPen(QColor(40, 140, 70), 1.5, Qt::DashLine));
  p.drawLine(QPointF(plot.left(), y_of(target_n_)), QPointF(plot.right(), y_of(target_n_)));

  if (samples_.empty()) return;
  const double t1 = samples_.back().time_s;
  const double t0 = t1 - window_s_;
  const int columns = std::max(1, plot.width());
  p.setClipRect(plot);
  // Per pixel column the min..max of its samples, drawn as one thin polyline that runs down
  // and up each column: one draw call, no wide-pen stroking (which cost the grabbers CPU).
  // An invalid sample breaks the line: a gap, never a zero.
  p.setPen(QPen(QColor(30, 90, 200), 0));
  QPolygonF line;
  line.reserve(2 * columns + 2);
  auto flush_line = [&] {
    if (line.size() >= 2) p.drawPolyline(line);
    line.clear();
  };
  int col = -1;
  float lo = 0, hi = 0;
  bool have = false;
  auto close_column = [&] {
    if (!have) return;
    const double x = plot.left() + col + 0.5;
    line << QPointF(x, y_of(hi)) << QPointF(x, y_of(lo));
  };
  for (const Point& s : samples_) {
    const int c = std::clamp(static_cast<int>((s.time_s - t0) / window_s_ * columns), 0, columns - 1);
    if (c != col) {
      close_column();
      col = c;
      have = false;
    }
    if (!s.valid) {
      close_column();
      have = false;
      flush_line();
      continue;
    }
    lo = have ? std::min(lo, s.f_n) : s.f_n;
    hi = have ? std::max(hi, s.f_n) : s.f_n;
    have = true;
  }
  close_column();
  flush_line();
}

}  // namespace palpation::gui

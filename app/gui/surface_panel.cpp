#include "gui/surface_panel.h"

#include <core/numbers.h>
#include <surface/strain.h>

#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QLineEdit>
#include <QPainter>
#include <QPainterPath>
#include <QPushButton>
#include <QSignalBlocker>
#include <QTableWidget>
#include <QVBoxLayout>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::gui {

namespace {

const QColor kSeriesColours[] = {QColor(30, 110, 200), QColor(220, 90, 30),  QColor(40, 160, 60),  QColor(170, 50, 170),
                                 QColor(0, 150, 160),  QColor(180, 150, 0),  QColor(120, 80, 40),  QColor(90, 90, 90)};

QString percent(double strain) {
  return std::isfinite(strain) ? QString::fromStdString(numbers::format_fixed(100.0 * strain, 2)) : QStringLiteral("--");
}

}  // namespace

StrainPlot::StrainPlot(QWidget* parent) : QWidget(parent) {
  setMinimumSize(220, 110);
  setAttribute(Qt::WA_OpaquePaintEvent);
}

void StrainPlot::set_series(const std::vector<std::vector<pipeline::StrainPoint>>& series,
                            const std::vector<QString>& labels) {
  series_ = series;
  labels_ = labels;
  update();
}

std::size_t StrainPlot::point_count() const {
  std::size_t n = 0;
  for (const auto& s : series_)
    for (const auto& q : s) n += std::isfinite(q.strain);
  return n;
}

void StrainPlot::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(250, 250, 250));
  const QRect plot = rect().adjusted(44, 8, -8, -20);
  p.setPen(QColor(200, 200, 200));
  p.drawRect(plot);
  double top = 1.0;  // %, symmetric; grows with the data
  double t0 = 0, t1 = 0;
  bool any = false;
  for (const auto& s : series_)
    for (const auto& q : s) {
      if (!std::isfinite(q.strain)) continue;
      top = std::max(top, std::ceil(std::abs(100.0 * q.strain)));
      t0 = any ? std::min(t0, q.time_s) : q.time_s;
      t1 = any ? std::max(t1, q.time_s) : q.time_s;
      any = true;
    }
  p.setPen(QColor(90, 90, 90));
  p.drawText(QRect(0, plot.top() - 6, 40, 14), Qt::AlignRight, QStringLiteral("+%1").arg(top, 0, 'f', 0));
  p.drawText(QRect(0, plot.center().y() - 7, 40, 14), Qt::AlignRight, QStringLiteral("0"));
  p.drawText(QRect(0, plot.bottom() - 8, 40, 14), Qt::AlignRight, QStringLiteral("-%1").arg(top, 0, 'f', 0));
  p.drawText(QRect(plot.left(), plot.bottom() + 2, plot.width(), 16), Qt::AlignCenter, tr("lateral strain [%] (eq. 3.18)"));
  p.setPen(QColor(225, 225, 225));
  p.drawLine(plot.left(), plot.center().y(), plot.right(), plot.center().y());
  if (!any) return;
  const double span = std::max(1.0, t1 - t0);
  p.setRenderHint(QPainter::Antialiasing, true);
  for (std::size_t k = 0; k < series_.size(); ++k) {
    QPainterPath path;
    bool open = false;
    for (const auto& q : series_[k]) {
      if (!std::isfinite(q.strain)) {
        open = false;
        continue;
      }
      const QPointF at(plot.left() + (q.time_s - t0) / span * plot.width(),
                       plot.center().y() - std::clamp(100.0 * q.strain / top, -1.0, 1.0) * plot.height() / 2.0);
      if (!open) path.moveTo(at);
      else path.lineTo(at);
      open = true;
    }
    const QColor c = kSeriesColours[k % (sizeof kSeriesColours / sizeof kSeriesColours[0])];
    p.setPen(QPen(c, 1.3));
    p.drawPath(path);
    if (k < labels_.size()) p.drawText(plot.left() + 4 + static_cast<int>(k) * 52, plot.top() + 12, labels_[k]);
  }
}

// ---------------------------------------------------------------------------------------

SurfacePanel::SurfacePanel(QWidget* parent) : QWidget(parent) {
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  auto* left = new QVBoxLayout;
  auto* buttons = new QHBoxLayout;
  place_ = new QPushButton(tr("Place templates"), this);
  place_->setCheckable(true);
  place_->setToolTip(tr("Left clicks on the left view place 50x50 surface templates (numbered in click order)"));
  region_button_ = new QPushButton(tr("Scan region"), this);
  region_button_->setCheckable(true);
  region_button_->setToolTip(tr("Two left clicks on the left view: the corners of a region sampled by a template lattice"));
  start_ = new QPushButton(tr("Start"), this);
  stop_ = new QPushButton(tr("Stop"), this);
  clear_ = new QPushButton(tr("Clear"), this);
  for (auto* b : {place_, region_button_, start_, stop_, clear_}) buttons->addWidget(b);
  left->addLayout(buttons);
  auto* pairs_row = new QHBoxLayout;
  pairs_row->addWidget(new QLabel(tr("Pairs:"), this));
  pairs_ = new QLineEdit(this);
  pairs_->setPlaceholderText(tr("consecutive clicks (0-1,1-2,...); or e.g. 0-1,2-3"));
  pairs_row->addWidget(pairs_);
  left->addLayout(pairs_row);
  state_ = new QLabel(tr("Surface: no templates - Place templates, click the lung in the left view, then Start"), this);
  QFont bold = state_->font();
  bold.setBold(true);
  state_->setFont(bold);
  state_->setWordWrap(true);
  message_ = new QLabel(this);
  message_->setWordWrap(true);
  stiff_ = new QLabel(this);
  stiff_->setWordWrap(true);
  left->addWidget(state_);
  left->addWidget(message_);
  left->addWidget(stiff_);
  table_ = new QTableWidget(0, 4, this);
  table_->setHorizontalHeaderLabels({tr("pair"), tr("strain %"), tr("swing p-p %"), tr("rank")});
  table_->verticalHeader()->setVisible(false);
  table_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  table_->horizontalHeader()->setSectionResizeMode(QHeaderView::Stretch);
  left->addWidget(table_, 1);
  layout->addLayout(left, 1);
  plot_ = new StrainPlot(this);
  layout->addWidget(plot_, 1);

  connect(place_, &QPushButton::toggled, this, [this](bool on) {
    if (on) set_mode(ClickMode::templates);
    else if (mode_ == ClickMode::templates) set_mode(ClickMode::none);
  });
  connect(region_button_, &QPushButton::toggled, this, [this](bool on) {
    if (on) set_mode(ClickMode::region_first_corner);
    else if (mode_ == ClickMode::region_first_corner || mode_ == ClickMode::region_second_corner) set_mode(ClickMode::none);
  });
  connect(start_, &QPushButton::clicked, this, [this] {
    set_mode(ClickMode::none);
    starting_ = true;  // the view stays the templates' until the start is answered
    emit startRequested();
  });
  connect(stop_, &QPushButton::clicked, this, [this] {
    starting_ = false;  // a start still on its way is dropped (it is never answered)
    emit stopRequested();
  });
  connect(clear_, &QPushButton::clicked, this, &SurfacePanel::clear);
  update_buttons();
}

void SurfacePanel::set_mode(ClickMode mode) {
  mode_ = mode;
  {
    const QSignalBlocker a(place_), b(region_button_);
    place_->setChecked(mode == ClickMode::templates);
    region_button_->setChecked(mode == ClickMode::region_first_corner || mode == ClickMode::region_second_corner);
  }
  if (mode == ClickMode::templates) message_->setText(tr("click the surface in the LEFT view to place templates"));
  else if (mode == ClickMode::region_first_corner) message_->setText(tr("click the scan region's first corner in the LEFT view"));
  else if (mode == ClickMode::region_second_corner) message_->setText(tr("click the opposite corner"));
  if (mode != ClickMode::region_second_corner) corner_.reset();
  update_buttons();
}

void SurfacePanel::add_click(cv::Point2d px) {
  if (mode_ == ClickMode::templates) {
    clicks_.push_back(px);
    message_->setText(tr("template %1 at (%2, %3)").arg(clicks_.size() - 1).arg(px.x, 0, 'f', 1).arg(px.y, 0, 'f', 1));
  } else if (mode_ == ClickMode::region_first_corner) {
    corner_ = px;
    set_mode(ClickMode::region_second_corner);
    return;
  } else if (mode_ == ClickMode::region_second_corner && corner_) {
    const cv::Point2d a = *corner_;
    const cv::Rect2d r(std::min(a.x, px.x), std::min(a.y, px.y), std::abs(px.x - a.x), std::abs(px.y - a.y));
    if (r.width < 1 || r.height < 1) {
      message_->setText(tr("scan region: the corners must differ in x and y"));
    } else {
      region_ = r;
      message_->setText(tr("scan region %1,%2,%3,%4").arg(r.x, 0, 'f', 0).arg(r.y, 0, 'f', 0).arg(r.width, 0, 'f', 0)
                            .arg(r.height, 0, 'f', 0));
    }
    set_mode(ClickMode::none);
  } else {
    return;
  }
  update_buttons();
  emit pendingChanged();
}

Result<pipeline::SurfaceRequest> SurfacePanel::request() const {
  pipeline::SurfaceRequest r;
  r.clicks = clicks_;
  r.scan_region = region_;
  const std::string text = pairs_->text().trimmed().toStdString();
  if (!text.empty()) {
    auto p = surface::parse_pairs(text, static_cast<int>(clicks_.size()));
    if (!p.ok()) return Result<pipeline::SurfaceRequest>::failure("pairs: " + p.error());
    r.pairs = *p;
  }
  return r;
}

void SurfacePanel::clear() {
  set_mode(ClickMode::none);
  starting_ = false;
  clicks_.clear();
  region_.reset();
  message_->clear();
  emit stopRequested();
  emit pendingChanged();
}

void SurfacePanel::update_buttons() {
  start_->setEnabled(!clicks_.empty() || region_.has_value());
  stop_->setEnabled(tracking_);
}

void SurfacePanel::show_start_result(bool started, const QString& message) {
  message_->setText(message);
  starting_ = false;
  if (started) {
    tracking_ = true;  // before the first snapshot arrives
    clicks_.clear();  // they are the tracker's templates now
    region_.reset();
    emit pendingChanged();
  }
  update_buttons();
}

void SurfacePanel::show_snapshot(const std::shared_ptr<const pipeline::SurfaceSnapshot>& s) {
  if (!s) return;
  snapshot_ = s;
  tracking_ = s->tracking;
  state_->setText(tr("Surface: %1").arg(s->status));
  // The table: every pair, strain now, swing and rank (rank order once ranked).
  const int rows = static_cast<int>(s->pairs.size());
  table_->setRowCount(rows);
  std::vector<int> order(static_cast<std::size_t>(rows));
  for (int i = 0; i < rows; ++i) order[static_cast<std::size_t>(i)] = i;
  std::vector<const surface::PairStrain*> by_pair(static_cast<std::size_t>(rows), nullptr);
  for (const auto& r : s->ranked)
    if (r.pair >= 0 && r.pair < rows) by_pair[static_cast<std::size_t>(r.pair)] = &r;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const auto* ra = by_pair[static_cast<std::size_t>(a)];
    const auto* rb = by_pair[static_cast<std::size_t>(b)];
    const int ka = ra && ra->rank > 0 ? ra->rank : 1 << 30, kb = rb && rb->rank > 0 ? rb->rank : 1 << 30;
    return ka < kb;
  });
  for (int row = 0; row < rows; ++row) {
    const int p = order[static_cast<std::size_t>(row)];
    const auto& pair = s->pairs[static_cast<std::size_t>(p)];
    const auto* r = by_pair[static_cast<std::size_t>(p)];
    const QString cells[4] = {
        QStringLiteral("%1-%2").arg(pair.a).arg(pair.b),
        percent(s->strain_now[static_cast<std::size_t>(p)]),
        r && r->swing.samples >= 2 ? percent(r->swing.peak_to_peak) : QStringLiteral("--"),
        r && r->rank > 0 ? QString::number(r->rank) : QStringLiteral("--")};
    for (int c = 0; c < 4; ++c) {
      auto* item = table_->item(row, c);
      if (!item) table_->setItem(row, c, item = new QTableWidgetItem);
      item->setText(cells[c]);
    }
  }
  std::vector<QString> labels;
  for (std::size_t k = 0; k < s->strain_series.size(); ++k)
    labels.push_back(QStringLiteral("%1-%2").arg(s->pairs[k].a).arg(s->pairs[k].b));
  plot_->set_series(s->strain_series, labels);
  if (!s->tracking) stiff_->clear();
  else if (!s->map) stiff_->setText(tr("strain map: after the first analysis, with two or more pairs"));
  else if (!s->map->stiff.found) stiff_->setText(tr("strain map: %1").arg(QString::fromStdString(s->map->stiff.reason)));
  else
    stiff_->setText(tr("palpate here first: around (%1, %2), confidence %3 (%4 pairs stretch least)")
                        .arg(s->map->stiff.centre_px.x, 0, 'f', 0)
                        .arg(s->map->stiff.centre_px.y, 0, 'f', 0)
                        .arg(s->map->stiff.confidence, 0, 'f', 2)
                        .arg(s->map->stiff.pairs_inside));
  update_buttons();
}

QString SurfacePanel::state_text() const { return state_->text(); }
QString SurfacePanel::message_text() const { return message_->text(); }
QString SurfacePanel::stiff_region_text() const { return stiff_->text(); }
int SurfacePanel::pair_row_count() const { return table_->rowCount(); }
QString SurfacePanel::pair_cell(int row, int column) const {
  const auto* item = table_->item(row, column);
  return item ? item->text() : QString();
}

void draw_pending_surface(cv::Mat& bgr, const std::vector<cv::Point2d>& clicks, const std::optional<cv::Rect2d>& region,
                          int template_size_px) {
  if (bgr.empty() || bgr.type() != CV_8UC3) return;
  const cv::Scalar colour(255, 220, 0);
  const int h = template_size_px / 2;
  for (std::size_t i = 0; i < clicks.size(); ++i) {
    const cv::Point c(static_cast<int>(std::lround(clicks[i].x)), static_cast<int>(std::lround(clicks[i].y)));
    cv::rectangle(bgr, cv::Rect(c.x - h, c.y - h, 2 * h, 2 * h), colour, 1, cv::LINE_AA);
    cv::putText(bgr, std::to_string(i), c + cv::Point(h + 2, -h), cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv::LINE_AA);
  }
  if (region) cv::rectangle(bgr, cv::Rect(*region), colour, 1, cv::LINE_4);
}

}  // namespace palpation::gui

#include "gui/force_panel.h"

#include "gui/force_plot.h"

#include <QDoubleSpinBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QProgressBar>
#include <QPushButton>
#include <QVBoxLayout>

#include <algorithm>
#include <cmath>

namespace palpation::gui {

QString force_text(const std::optional<hal::ForceSample>& s) {
  if (!s || !s->force_valid || !std::isfinite(s->f_n)) return QStringLiteral("--");
  return QStringLiteral("%1 N").arg(s->f_n, 0, 'f', 2);
}

ForcePanel::ForcePanel(std::shared_ptr<const Clock> clock, QWidget* parent) : QWidget(parent), clock_(std::move(clock)) {
  // Left: the number a person reads at a glance; right: the last ten seconds.
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  auto* readout = new QWidget(this);
  auto* column = new QVBoxLayout(readout);
  column->setContentsMargins(0, 0, 0, 0);
  auto* caption = new QLabel(tr("Force |F|"), readout);
  caption->setStyleSheet("color: #555;");
  value_ = new QLabel("--", readout);
  QFont big = value_->font();
  big.setPointSizeF(big.pointSizeF() * 2.6);
  big.setBold(true);
  value_->setFont(big);
  value_->setMinimumWidth(value_->fontMetrics().horizontalAdvance("88.88 N") + 8);
  components_ = new QLabel(readout);
  components_->setStyleSheet("color: #444;");
  auto* target_row = new QHBoxLayout;
  target_ = new QDoubleSpinBox(readout);
  target_->setRange(0.5, 30.0);
  target_->setSingleStep(0.5);
  target_->setDecimals(1);
  target_->setSuffix(" N");
  target_->setValue(8.0);  // thesis 2.6: every point pressed to the same peak force, 8 N
  target_->setToolTip(tr("Target peak force for each palpation press"));
  target_row->addWidget(new QLabel(tr("Target"), readout));
  target_row->addWidget(target_);
  target_row->addStretch(1);
  tare_ = new QPushButton(tr("Tare"), readout);
  tare_->setObjectName("tareButton");
  target_row->addWidget(tare_);
  tare_status_ = new QLabel(readout);
  tare_status_->setStyleSheet("color: #555;");
  tare_status_->setWordWrap(true);
  bar_ = new QProgressBar(readout);
  bar_->setRange(0, 1000);
  bar_->setTextVisible(false);
  bar_->setFixedHeight(14);
  cue_ = new QLabel(readout);
  column->addWidget(caption);
  column->addWidget(value_);
  column->addWidget(components_);
  column->addSpacing(6);
  column->addLayout(target_row);
  column->addWidget(bar_);
  column->addWidget(cue_);
  column->addWidget(tare_status_);
  column->addStretch(1);
  readout->setFixedWidth(std::max(230, value_->minimumWidth() + 20));
  layout->addWidget(readout);
  plot_ = new ForcePlot(this);
  layout->addWidget(plot_, 1);
  connect(target_, qOverload<double>(&QDoubleSpinBox::valueChanged), this, [this](double v) {
    plot_->set_target_n(v);
    refresh();
    emit targetChanged(v);
  });
  connect(tare_, &QPushButton::clicked, this, [this] {
    tare_status_->setText(tr("taring: keep the tool in air..."));
    emit tareRequested();
  });
  refresh_tare_button();
  refresh_timer_.setInterval(50);  // 20 Hz: readable, and cheap next to 1 kHz data
  connect(&refresh_timer_, &QTimer::timeout, this, &ForcePanel::refresh);
  refresh_timer_.start();
  refresh();
}

double ForcePanel::target_n() const { return target_->value(); }
void ForcePanel::set_target_n(double target_n) { target_->setValue(target_n); }
QString ForcePanel::value_text() const { return value_->text(); }

std::optional<hal::ForceSample> ForcePanel::current() const {
  if (!capturing_ || !latest_ || latest_arrival_s_ < 0.0) return std::nullopt;
  if (clock_->now_s() - latest_arrival_s_ > stale_after_s_) return std::nullopt;
  if (!latest_->force_valid || !std::isfinite(latest_->f_n)) return std::nullopt;
  return latest_;
}

void ForcePanel::add_samples(const std::vector<hal::ForceSample>& samples) {
  if (samples.empty()) return;
  plot_->add_samples(samples);
  latest_ = samples.back();
  latest_arrival_s_ = clock_->now_s();
}

void ForcePanel::set_tare_available(bool available, const QString& why_not) {
  tare_available_ = available;
  tare_why_not_ = why_not;
  refresh_tare_button();
}

QString ForcePanel::tare_status() const { return tare_status_->text(); }

void ForcePanel::tare_started(bool ok, const QString& message) {
  // The device averages the next samples itself; its readings go to zero once it has them.
  tare_status_->setText(ok ? tr("tare: averaging the next 200 samples (tool in air)") : message);
}

void ForcePanel::refresh_tare_button() {
  tare_->setEnabled(tare_available_ && capturing_);
  if (!tare_available_)
    tare_->setToolTip(tare_why_not_.isEmpty() ? tr("This force sensor cannot tare") : tare_why_not_);
  else if (!capturing_)
    tare_->setToolTip(tr("Start capturing first: the tare averages the next samples"));
  else
    tare_->setToolTip(tr("Tare with the tool in air: the mean of the next 200 samples (0.2 s at 1 kHz) becomes zero force"));
}

void ForcePanel::set_capturing(bool capturing) {
  capturing_ = capturing;
  refresh_tare_button();
  if (capturing) {
    plot_->clear();
    latest_.reset();
  }
  refresh();
}

void ForcePanel::refresh() {
  const auto s = current();
  value_->setText(force_text(s));
  if (s) {
    components_->setText(QStringLiteral("fx %1 N   fy %2 N").arg(s->fx_n, 0, 'f', 2).arg(s->fy_n, 0, 'f', 2));
  } else {
    components_->setText(QStringLiteral("fx --   fy --"));
  }
  const double target = target_->value();
  const double tol_n = 1.0;  // thesis: operator error about +/- 1 N
  QString cue, colour;
  if (!s) {
    cue = capturing_ ? tr("no valid force") : tr("not capturing");
    colour = "#888";
  } else if (s->f_n < 0.3) {
    cue = tr("no contact");
    colour = "#888";
  } else if (s->f_n < target - tol_n) {
    cue = tr("below target");
    colour = "#c77d00";
  } else if (s->f_n <= target + tol_n) {
    cue = tr("ON TARGET");
    colour = "#1f9a4a";
  } else {
    cue = tr("ABOVE TARGET - ease off");
    colour = "#c62828";
  }
  cue_->setText(cue);
  const double frac = s ? std::clamp(s->f_n / (1.5 * target), 0.0, 1.0) : 0.0;
  bar_->setValue(static_cast<int>(std::lround(frac * 1000)));
  if (colour != bar_colour_) {  // style sheets are costly to re-apply at 20 Hz
    bar_colour_ = colour;
    bar_->setStyleSheet(QStringLiteral("QProgressBar { border: 1px solid #bbb; border-radius: 3px; background: #eee; }"
                                       "QProgressBar::chunk { background: %1; }")
                            .arg(colour));
    cue_->setStyleSheet(QStringLiteral("color: %1; font-weight: bold;").arg(colour));
  }
  plot_->update();
}

}  // namespace palpation::gui

#include "gui/control_bar.h"

#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QVBoxLayout>

#include <cmath>

namespace palpation::gui {

using acquisition::CaptureThread;
using acquisition::ThreadState;

QString milliseconds_text(double seconds) {
  if (!std::isfinite(seconds)) return QStringLiteral("--");
  return QStringLiteral("%1 ms").arg(seconds * 1000.0, 0, 'f', 1);
}

namespace {

const char* state_colour(ThreadState s) {
  switch (s) {
    case ThreadState::Running:
    case ThreadState::Waiting: return "#1f9a4a";
    case ThreadState::Ready:
    case ThreadState::Initialised: return "#555";
    case ThreadState::Blocked: return "#c77d00";
    case ThreadState::Terminated: return "#888";
  }
  return "#555";
}

}  // namespace

ControlBar::ControlBar(acquisition::CaptureSession& session, QWidget* parent) : QWidget(parent), session_(session) {
  // Row 1: the controls and the thread states; row 2: the counters.
  auto* rows = new QVBoxLayout(this);
  rows->setContentsMargins(0, 0, 0, 0);
  rows->setSpacing(4);
  auto* layout = new QHBoxLayout;
  rows->addLayout(layout);
  start_ = new QPushButton(tr("Start Capturing"), this);
  stop_ = new QPushButton(tr("Stop Capturing"), this);
  start_->setMinimumWidth(140);
  stop_->setMinimumWidth(140);
  layout->addWidget(start_);
  layout->addWidget(stop_);
  layout->addSpacing(16);
  for (int i = 0; i < acquisition::kCaptureThreadCount; ++i) {
    states_[i] = new QLabel(this);
    states_[i]->setMinimumWidth(states_[i]->fontMetrics().horizontalAdvance("right camera: terminated") + 12);
    layout->addWidget(states_[i]);
  }
  layout->addStretch(1);
  counters_ = new QLabel(this);
  counters_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  counters_->setStyleSheet("color: #444;");
  rows->addWidget(counters_);
  connect(start_, &QPushButton::clicked, &session_, &acquisition::CaptureSession::start_capturing);
  connect(stop_, &QPushButton::clicked, &session_, &acquisition::CaptureSession::stop_capturing);
  connect(&session_, &acquisition::CaptureSession::capturingChanged, this, &ControlBar::refresh);
  connect(&session_, &acquisition::CaptureSession::threadStateChanged, this, &ControlBar::refresh);
  refresh_timer_.setInterval(200);
  connect(&refresh_timer_, &QTimer::timeout, this, &ControlBar::refresh);
  refresh_timer_.start();
  refresh();
}

void ControlBar::refresh() {
  const bool capturing = session_.is_capturing();
  start_->setEnabled(!capturing);
  stop_->setEnabled(capturing);
  for (int i = 0; i < acquisition::kCaptureThreadCount; ++i) {
    const auto t = static_cast<CaptureThread>(i);
    if (t == CaptureThread::Force && !session_.has_force()) {
      states_[i]->setText(tr("force sensor: none"));
      continue;
    }
    const ThreadState s = session_.state(t);
    states_[i]->setText(QStringLiteral("%1: <b><span style='color:%2'>%3</span></b>")
                            .arg(acquisition::to_string(t), state_colour(s), acquisition::to_string(s)));
    states_[i]->setToolTip(session_.device_name(t) + (session_.device_status(t).isEmpty() ? QString() : "\n" + session_.device_status(t)));
  }
  const auto c = session_.counters();
  counters_->setText(QStringLiteral("rounds %1 · pairs %2 · dropped L/R %3/%4 · late %5 · incomplete %6 · "
                                    "unpaired L/R %10/%11 · skew %7 (max %8) · jitter rms %9")
                         .arg(c.rounds)
                         .arg(c.pairs)
                         .arg(c.dropped_left)
                         .arg(c.dropped_right)
                         .arg(c.late_rounds)
                         .arg(c.incomplete_rounds)
                         .arg(milliseconds_text(c.skew_last_s), milliseconds_text(c.skew_max_abs_s),
                              milliseconds_text(c.period_jitter_rms_s))
                         .arg(c.unpaired_left)
                         .arg(c.unpaired_right));
}

}  // namespace palpation::gui

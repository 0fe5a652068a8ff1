#include "gui/replay_panel.h"

#include <QComboBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QSignalBlocker>
#include <QSlider>
#include <QSpinBox>

namespace palpation::gui {

namespace {
// Speed box entries: the factor, 0 = as fast as possible.
const double kSpeeds[] = {0.25, 0.5, 1.0, 2.0, 4.0, 0.0};
}  // namespace

ReplayPanel::ReplayPanel(QWidget* parent) : QWidget(parent) {
  auto* row = new QHBoxLayout(this);
  row->setContentsMargins(0, 0, 0, 0);
  title_ = new QLabel(tr("Replay: no session (File > Open session...)"), this);
  back_ = new QPushButton(tr("\u25C0|"), this);
  back_->setToolTip(tr("one frame back (pauses)"));
  play_ = new QPushButton(tr("Play"), this);
  forward_ = new QPushButton(tr("|\u25B6"), this);
  forward_->setToolTip(tr("one frame forward (pauses)"));
  slider_ = new QSlider(Qt::Horizontal, this);
  slider_->setTracking(false);  // seek on release, not on every pixel of a drag
  frame_ = new QSpinBox(this);
  frame_->setToolTip(tr("frame (video position)"));
  frame_->setKeyboardTracking(false);
  speed_ = new QComboBox(this);
  for (double s : kSpeeds) speed_->addItem(s > 0 ? QString("%1x").arg(s) : tr("as fast as possible"));
  speed_->setCurrentIndex(2);
  time_ = new QLabel(this);
  time_->setMinimumWidth(220);
  row->addWidget(title_);
  row->addWidget(back_);
  row->addWidget(play_);
  row->addWidget(forward_);
  row->addWidget(slider_, 1);
  row->addWidget(frame_);
  row->addWidget(speed_);
  row->addWidget(time_);

  connect(play_, &QPushButton::clicked, this, [this] {
    if (!player_) return;
    if (player_->playing()) player_->pause();
    else player_->play();
  });
  connect(back_, &QPushButton::clicked, this, [this] {
    if (player_) player_->step(-1);
  });
  connect(forward_, &QPushButton::clicked, this, [this] {
    if (player_) player_->step(1);
  });
  connect(slider_, &QSlider::valueChanged, this, [this](int v) {
    if (player_ && !updating_) (void)player_->seek(v);
  });
  connect(frame_, qOverload<int>(&QSpinBox::valueChanged), this, [this](int v) {
    if (player_ && !updating_) (void)player_->seek(v);
  });
  connect(speed_, qOverload<int>(&QComboBox::currentIndexChanged), this, &ReplayPanel::apply_speed);
  set_player(nullptr, QString());
}

void ReplayPanel::set_player(acquisition::SessionPlayer* player, const QString& title) {
  player_ = player;
  setEnabled(player != nullptr);
  if (!player) return;
  title_->setText(tr("Replay: %1").arg(title));
  const int last = static_cast<int>(player->frame_count() - 1);
  {
    const QSignalBlocker b1(slider_), b2(frame_);
    slider_->setRange(0, last);
    frame_->setRange(0, last);
  }
  apply_speed(speed_->currentIndex());
  show_playing(player->playing());
  show_position(player->position(), player->time_of(std::max<std::int64_t>(player->position(), 0)));
}

void ReplayPanel::apply_speed(int index) {
  if (!player_ || index < 0 || index >= static_cast<int>(std::size(kSpeeds))) return;
  const double s = kSpeeds[index];
  player_->set_as_fast(s <= 0);
  if (s > 0) (void)player_->set_speed(s);
}

void ReplayPanel::show_position(qint64 position, double time_s) {
  if (!player_) return;
  updating_ = true;
  if (position >= 0) {
    slider_->setValue(static_cast<int>(position));
    frame_->setValue(static_cast<int>(position));
  }
  updating_ = false;
  const double end_s = player_->time_of(player_->frame_count() - 1);
  time_->setText(tr("%1 s / %2 s   frame %3 / %4")
                     .arg(time_s, 0, 'f', 3)
                     .arg(end_s, 0, 'f', 3)
                     .arg(position)
                     .arg(player_->frame_count() - 1));
}

void ReplayPanel::show_playing(bool playing) { play_->setText(playing ? tr("Pause") : tr("Play")); }

}  // namespace palpation::gui

#pragma once
// The replay timeline of an opened session: play / pause, step one frame back and forward,
// a slider and a frame number to seek, the speed (0.25x .. 4x, or as fast as possible), and
// the current time and frame. It drives an acquisition::SessionPlayer; the window feeds the
// player's pairs to the views and the live pipeline exactly as it feeds captured ones.

#include <acquisition/session_player.h>

#include <QWidget>

class QComboBox;
class QLabel;
class QPushButton;
class QSlider;
class QSpinBox;

namespace palpation::gui {

class ReplayPanel final : public QWidget {
  Q_OBJECT

 public:
  explicit ReplayPanel(QWidget* parent = nullptr);

  // The player to control (not owned; null: the panel is disabled).
  void set_player(acquisition::SessionPlayer* player, const QString& title);

  QPushButton* play_button() const { return play_; }
  QPushButton* step_back_button() const { return back_; }
  QPushButton* step_forward_button() const { return forward_; }
  QSlider* slider() const { return slider_; }
  QSpinBox* frame_box() const { return frame_; }
  QComboBox* speed_box() const { return speed_; }
  QLabel* time_label() const { return time_; }

 public slots:
  // From the player (queued): the pair at `position` was delivered.
  void show_position(qint64 position, double time_s);
  void show_playing(bool playing);

 private:
  void apply_speed(int index);

  acquisition::SessionPlayer* player_ = nullptr;
  QLabel* title_ = nullptr;
  QPushButton* play_ = nullptr;
  QPushButton* back_ = nullptr;
  QPushButton* forward_ = nullptr;
  QSlider* slider_ = nullptr;
  QSpinBox* frame_ = nullptr;
  QComboBox* speed_ = nullptr;
  QLabel* time_ = nullptr;
  bool updating_ = false;  // the player moved the controls: not a user seek
};

}  // namespace palpation::gui

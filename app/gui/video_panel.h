#pragma once
// Left and right live views side by side. Each pair updates both views; a 100 ms check
// marks a view STALE once no pair has arrived for stale_after_s (default 0.3 s), NO SIGNAL
// before the first frame, STOPPED after Stop Capturing.

#include <core/clock.h>
#include <hal/types.h>

#include <QTimer>
#include <QWidget>

#include <memory>

namespace palpation::gui {

class EyeView;

class VideoPanel final : public QWidget {
  Q_OBJECT

 public:
  explicit VideoPanel(std::shared_ptr<const Clock> clock, QWidget* parent = nullptr);

  EyeView* eye(hal::SourceId eye) const;
  long long pairs_shown() const { return pairs_shown_; }
  double stale_after_s() const { return stale_after_s_; }
  void set_stale_after_s(double s) { stale_after_s_ = s; }

 public slots:
  void show_pair(const palpation::hal::StereoPair& pair);
  void set_capturing(bool capturing);
  // A replay paused (or stepped): the views say PAUSED instead of STALE.
  void set_paused(bool paused);

 private:
  void check_staleness();

  std::shared_ptr<const Clock> clock_;
  EyeView* left_ = nullptr;
  EyeView* right_ = nullptr;
  QTimer staleness_timer_;
  double last_pair_s_ = -1.0;  // clock time of the last pair shown, < 0: none since start
  double stale_after_s_ = 0.3;
  bool capturing_ = false;
  bool paused_ = false;
  long long pairs_shown_ = 0;
};

}  // namespace palpation::gui

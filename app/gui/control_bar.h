#pragma once
// Start Capturing / Stop Capturing, the state of each capture thread (thesis fig. 2.11) and
// the session's counters (dropped frames per eye, late and incomplete rounds, left-right
// skew, round period jitter), refreshed five times a second.

#include <acquisition/capture_session.h>

#include <QTimer>
#include <QWidget>

#include <array>

class QLabel;
class QPushButton;

namespace palpation::gui {

class ControlBar final : public QWidget {
  Q_OBJECT

 public:
  explicit ControlBar(acquisition::CaptureSession& session, QWidget* parent = nullptr);

  QPushButton* start_button() const { return start_; }
  QPushButton* stop_button() const { return stop_; }
  QLabel* state_label(acquisition::CaptureThread thread) const { return states_[static_cast<int>(thread)]; }
  QLabel* counters_label() const { return counters_; }

 public slots:
  void refresh();

 private:
  acquisition::CaptureSession& session_;
  QPushButton* start_ = nullptr;
  QPushButton* stop_ = nullptr;
  std::array<QLabel*, acquisition::kCaptureThreadCount> states_{};
  QLabel* counters_ = nullptr;
  QTimer refresh_timer_;
};

// "0.4 ms" / "--" for NaN.
QString milliseconds_text(double seconds);

}  // namespace palpation::gui

#pragma once
// Live force: |F| in N with fx / fy, a target-force cue (default 8 N, the thesis's peak
// force; +/- 1 N band) and the scrolling plot of every sample. Shows "--" whenever the
// force is not valid or no sample arrived for stale_after_s: never a number that is not current.
// Tare (tool in air) asks for the current reading to become zero; the panel only asks
// (tareRequested): the capture session's force thread does it on the device it owns.

#include <core/clock.h>
#include <hal/types.h>

#include <QTimer>
#include <QWidget>

#include <memory>
#include <optional>
#include <vector>

class QDoubleSpinBox;
class QLabel;
class QPushButton;
class QProgressBar;

namespace palpation::gui {

class ForcePlot;

class ForcePanel final : public QWidget {
  Q_OBJECT

 public:
  explicit ForcePanel(std::shared_ptr<const Clock> clock, QWidget* parent = nullptr);

  double target_n() const;
  void set_target_n(double target_n);
  QString value_text() const;  // the big |F| label ("7.93 N" or "--")
  ForcePlot* plot() const { return plot_; }
  // The latest sample if it is valid and current.
  std::optional<hal::ForceSample> current() const;
  // Whether the device can tare, and if not, why (the disabled button's tooltip).
  void set_tare_available(bool available, const QString& why_not = {});
  QPushButton* tare_button() const { return tare_; }
  QString tare_status() const;

 public slots:
  void add_samples(const std::vector<palpation::hal::ForceSample>& samples);
  void set_capturing(bool capturing);
  // The answer to a tare request (CaptureSession::tareStarted).
  void tare_started(bool ok, const QString& message);

 signals:
  void targetChanged(double target_n);
  void tareRequested();

 private:
  void refresh();
  void refresh_tare_button();

  std::shared_ptr<const Clock> clock_;
  QLabel* value_ = nullptr;
  QLabel* components_ = nullptr;
  QLabel* cue_ = nullptr;
  QProgressBar* bar_ = nullptr;
  QDoubleSpinBox* target_ = nullptr;
  ForcePlot* plot_ = nullptr;
  QPushButton* tare_ = nullptr;
  QLabel* tare_status_ = nullptr;
  bool tare_available_ = false;
  QString tare_why_not_;
  QTimer refresh_timer_;
  std::optional<hal::ForceSample> latest_;
  double latest_arrival_s_ = -1.0;
  double stale_after_s_ = 0.3;
  bool capturing_ = false;
  QString bar_colour_;
};

// "7.93 N" for a valid sample, "--" otherwise.
QString force_text(const std::optional<hal::ForceSample>& sample);

}  // namespace palpation::gui

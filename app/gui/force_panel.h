#pragma once
// Live force: |F| in N with fx / fy, a target-force cue (default 8 N, the thesis's peak
// force; +/- 1 N band) and the scrolling plot of every sample. Shows "--" whenever the
// force is not valid or no sample arrived for stale_after_s: never a number that is not current.

#include <core/clock.h>
#include <hal/types.h>

#include <QTimer>
#include <QWidget>

#include <memory>
#include <optional>
#include <vector>

class QDoubleSpinBox;
class QLabel;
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

 public slots:
  void add_samples(const std::vector<palpation::hal::ForceSample>& samples);
  void set_capturing(bool capturing);

 signals:
  void targetChanged(double target_n);

 private:
  void refresh();

  std::shared_ptr<const Clock> clock_;
  QLabel* value_ = nullptr;
  QLabel* components_ = nullptr;
  QLabel* cue_ = nullptr;
  QProgressBar* bar_ = nullptr;
  QDoubleSpinBox* target_ = nullptr;
  ForcePlot* plot_ = nullptr;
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

#pragma once
// Scrolling plot of |F| over the last window_s seconds drawn from every interrogator sample
// (about 10 000 points at 1 kHz). Each pixel column draws the min..max of its samples, so
// no peak is lost to decimation; invalid samples leave a gap rather than a zero.

#include <hal/types.h>

#include <QWidget>

#include <deque>
#include <vector>

namespace palpation::gui {

class ForcePlot final : public QWidget {
  Q_OBJECT

 public:
  explicit ForcePlot(QWidget* parent = nullptr);

  void add_samples(const std::vector<hal::ForceSample>& samples);
  void clear();
  void set_target_n(double target_n);
  void set_window_s(double window_s) { window_s_ = window_s; }
  std::size_t sample_count() const { return samples_.size(); }
  QSize sizeHint() const override { return {420, 200}; }

 protected:
  void paintEvent(QPaintEvent* event) override;

 private:
  struct Point {
    double time_s;
    float f_n;
    bool valid;
  };
  std::deque<Point> samples_;
  double window_s_ = 10.0;
  double target_n_ = 8.0;
};

}  // namespace palpation::gui

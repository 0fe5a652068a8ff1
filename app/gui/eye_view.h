#pragma once
// One live camera view: the frame scaled to the widget (aspect kept), a small overlay with
// the frame index and time, and a large marker whenever the picture is not live
// ("NO SIGNAL", "STALE 0.8 s", "STOPPED") so a frozen frame is never shown as current.

#include <QImage>
#include <QString>
#include <QWidget>

namespace palpation::gui {

enum class FeedState { NoSignal, Live, Stale, Stopped };

class EyeView final : public QWidget {
  Q_OBJECT

 public:
  explicit EyeView(QString title, QWidget* parent = nullptr);

  void set_frame(const QImage& image, long long index, double time_s);
  void set_feed_state(FeedState state, double age_s = 0.0);
  void clear_frame();

  const QImage& image() const { return image_; }
  FeedState feed_state() const { return state_; }
  QString marker_text() const;  // empty while live
  QSize sizeHint() const override { return {480, 360}; }

 protected:
  void paintEvent(QPaintEvent* event) override;

 private:
  QString title_;
  QImage image_;
  long long index_ = -1;
  double time_s_ = 0.0;
  FeedState state_ = FeedState::NoSignal;
  double age_s_ = 0.0;
};

}  // namespace palpation::gui

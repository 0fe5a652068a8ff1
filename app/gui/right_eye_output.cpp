#include "gui/right_eye_output.h"

#include "gui/force_panel.h"
#include "gui/frame_image.h"

#include <QGuiApplication>
#include <QKeyEvent>
#include <QPainter>
#include <QScreen>
#include <QWindow>

#include <cmath>

namespace palpation::gui {

RightEyeOutput::RightEyeOutput(QWidget* parent) : QWidget(parent, Qt::Window | Qt::FramelessWindowHint) {
  setWindowTitle(tr("Right-eye output"));
  setAttribute(Qt::WA_OpaquePaintEvent);
  resize(640, 480);
}

Status RightEyeOutput::show_on_screen(int index) {
  const auto screens = QGuiApplication::screens();
  if (index < 0 || index >= screens.size())
    return Status::failure("--right-eye-screen " + std::to_string(index) + ": no such screen (have " +
                           std::to_string(screens.size()) + ", numbered from 0)");
  QScreen* screen = screens[index];
  setGeometry(screen->geometry());
  show();
  if (windowHandle()) windowHandle()->setScreen(screen);
  showFullScreen();
  return Status::success();
}

void RightEyeOutput::show_pair(const hal::StereoPair& pair) {
  if (pair.right.image.empty()) return;
  if (processor_) {
    cv::Mat processed = pair.right.image.clone();
    processor_(processed, pair);
    image_ = to_qimage(processed);
  } else {
    image_ = to_qimage(pair.right.image);
  }
  frame_time_s_ = pair.right.time_s;
  stale_ = false;
  update();
}

void RightEyeOutput::show_composed(const cv::Mat& bgr, double frame_time_s) {
  if (bgr.empty()) return;
  image_ = to_qimage(bgr);
  frame_time_s_ = frame_time_s;
  stale_ = false;
  update();
}

void RightEyeOutput::set_force(const std::optional<hal::ForceSample>& force, double target_n) {
  force_text_ = force_text(force);
  force_valid_ = force.has_value() && force->force_valid;
  force_n_ = force_valid_ ? force->f_n : 0.0;
  target_n_ = target_n;
  update();
}

void RightEyeOutput::keyPressEvent(QKeyEvent* event) {
  if (event->key() == Qt::Key_Escape) {
    hide();
    return;
  }
  QWidget::keyPressEvent(event);
}

void RightEyeOutput::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), Qt::black);
  QRect target = rect();
  if (!image_.isNull()) {
    const QSize s = image_.size().scaled(size(), Qt::KeepAspectRatio);
    target = QRect(QPoint((width() - s.width()) / 2, (height() - s.height()) / 2), s);
    p.setRenderHint(QPainter::SmoothPixmapTransform);
    p.drawImage(target, image_);
  }
  // Force text, bottom-left, colour-coded against the target (+/- 1 N).
  QFont f = font();
  f.setBold(true);
  f.setPointSizeF(std::max(14.0, target.height() / 24.0));
  p.setFont(f);
  QColor colour(230, 230, 230);
  if (force_valid_ && force_n_ >= 0.3) {
    if (force_n_ < target_n_ - 1.0) colour = QColor(255, 190, 60);
    else if (force_n_ <= target_n_ + 1.0) colour = QColor(80, 230, 120);
    else colour = QColor(255, 80, 80);
  }
  if (force_banner_) {
    const QString text = QStringLiteral("F %1   target %2 N").arg(force_text_).arg(target_n_, 0, 'f', 1);
    const QRect box = p.fontMetrics().boundingRect(text).adjusted(-12, -6, 12, 6);
    QRect banner(target.left() + 12, target.bottom() - box.height() - 12, box.width(), box.height());
    p.fillRect(banner, QColor(0, 0, 0, 160));
    p.setPen(colour);
    p.drawText(banner, Qt::AlignCenter, text);
  }
  if (stale_ || image_.isNull()) {
    const QString marker = image_.isNull() ? QStringLiteral("NO SIGNAL") : QStringLiteral("STALE");
    QRect m = p.fontMetrics().boundingRect(marker).adjusted(-18, -10, 18, 10);
    m.moveCenter(target.center());
    p.fillRect(m, QColor(200, 30, 30, 230));
    p.setPen(Qt::white);
    p.drawText(m, Qt::AlignCenter, marker);
  }
  if (paint_observer_ && !image_.isNull() && !stale_) paint_observer_(frame_time_s_);
}

}  // namespace palpation::gui

#include "gui/video_panel.h"

#include "gui/eye_view.h"
#include "gui/frame_image.h"

#include <QHBoxLayout>

namespace palpation::gui {

VideoPanel::VideoPanel(std::shared_ptr<const Clock> clock, QWidget* parent) : QWidget(parent), clock_(std::move(clock)) {
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->setSpacing(6);
  left_ = new EyeView(tr("LEFT"), this);
  right_ = new EyeView(tr("RIGHT"), this);
  layout->addWidget(left_);
  layout->addWidget(right_);
  staleness_timer_.setInterval(100);
  connect(&staleness_timer_, &QTimer::timeout, this, &VideoPanel::check_staleness);
  staleness_timer_.start();
}

EyeView* VideoPanel::eye(hal::SourceId eye) const { return eye == hal::SourceId::Right ? right_ : left_; }

void VideoPanel::show_pair(const hal::StereoPair& pair) {
  left_->set_frame(to_qimage(pair.left.image), pair.left.index, pair.left.time_s);
  right_->set_frame(to_qimage(pair.right.image), pair.right.index, pair.right.time_s);
  last_pair_s_ = clock_->now_s();
  ++pairs_shown_;
  if (capturing_) {
    left_->set_feed_state(FeedState::Live);
    right_->set_feed_state(FeedState::Live);
  }
}

void VideoPanel::set_paused(bool paused) {
  paused_ = paused;
  check_staleness();
}

void VideoPanel::set_capturing(bool capturing) {
  capturing_ = capturing;
  if (capturing) last_pair_s_ = -1.0;  // NO SIGNAL until the first pair of this run
  check_staleness();
}

void VideoPanel::check_staleness() {
  FeedState state = FeedState::Live;
  double age_s = 0.0;
  if (!capturing_) {
    state = pairs_shown_ > 0 ? FeedState::Stopped : FeedState::NoSignal;
  } else if (paused_ && last_pair_s_ >= 0.0) {
    state = FeedState::Paused;  // a replay held on its frame is not a stale feed
  } else if (last_pair_s_ < 0.0) {
    state = FeedState::NoSignal;
  } else {
    age_s = clock_->now_s() - last_pair_s_;
    if (age_s > stale_after_s_) state = FeedState::Stale;
  }
  left_->set_feed_state(state, age_s);
  right_->set_feed_state(state, age_s);
}

}  // namespace palpation::gui

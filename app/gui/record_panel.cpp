#include "gui/record_panel.h"

#include <pipeline/recording.h>

#include <QDateTime>
#include <QGridLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>

#include <filesystem>

namespace palpation::gui {

namespace {

QString size_text(std::uint64_t bytes) {
  if (bytes >= (10ull << 30)) return QString("%1 GB").arg(static_cast<double>(bytes) / (1ull << 30), 0, 'f', 0);
  if (bytes >= (1ull << 30)) return QString("%1 GB").arg(static_cast<double>(bytes) / (1ull << 30), 0, 'f', 1);
  return QString("%1 MB").arg(static_cast<double>(bytes) / (1ull << 20), 0, 'f', 0);
}

QString elapsed_text(double s) {
  const int total = static_cast<int>(s);
  return QString("%1:%2").arg(total / 60, 2, 10, QChar('0')).arg(total % 60, 2, 10, QChar('0'));
}

}  // namespace

QString default_session_name() {
  return QDateTime::currentDateTime().toString("'session-'yyyyMMdd-HHmmss");
}

RecordPanel::RecordPanel(RecordPanelContext context, QWidget* parent) : QWidget(parent), context_(std::move(context)) {
  auto* grid = new QGridLayout(this);
  grid->setContentsMargins(0, 0, 0, 0);
  indicator_ = new QLabel(this);
  indicator_->setMinimumWidth(60);
  record_ = new QPushButton(tr("Record"), this);
  record_->setToolTip(tr("Record both eyes (lossless), every force sample and the annotations into the folder below"));
  name_ = new QLineEdit(default_session_name(), this);
  name_->setToolTip(tr("Session folder name, inside %1").arg(QString::fromStdString(context_.folder)));
  notes_ = new QLineEdit(this);
  notes_->setPlaceholderText(tr("notes (saved in session.json)"));
  status_ = new QLabel(this);
  grid->addWidget(indicator_, 0, 0);
  grid->addWidget(record_, 0, 1);
  grid->addWidget(new QLabel(tr("Session:"), this), 0, 2);
  grid->addWidget(name_, 0, 3);
  grid->addWidget(notes_, 0, 4);
  grid->addWidget(status_, 1, 0, 1, 5);
  grid->setColumnStretch(3, 1);
  grid->setColumnStretch(4, 2);
  connect(record_, &QPushButton::clicked, this, [this] {
    const Status s = recording() ? stop_recording() : start_recording();
    if (!s) status_->setText(QString::fromStdString(s.error()));
  });
  refresh_timer_.setInterval(250);
  connect(&refresh_timer_, &QTimer::timeout, this, &RecordPanel::refresh);
  refresh();
}

RecordPanel::~RecordPanel() { (void)stop_recording(); }

Status RecordPanel::start_recording() {
  if (recorder_) return Status::success();
  if (!context_.session || !context_.rig) return Status::failure("recording: no capture session");
  const std::string name = name_->text().trimmed().toStdString();
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
    return Status::failure("session name '" + name + "': give a folder name without '/'");
  const std::string dir = (std::filesystem::path(context_.folder) / name).string();
  auto calib = pipeline::recording_calibration_yaml(context_.calibration_file, *context_.rig);
  if (!calib) return Status::failure(calib.error());
  auto meta = context_.metadata;
  meta.created_utc = hal::session::utc_now_iso8601();
  meta.name = name;
  meta.notes = notes_->text().trimmed().toStdString();
  auto r = acquisition::SessionRecorder::start(dir, meta, *calib, {}, context_.clock);
  if (!r) return Status::failure(r.error());
  recorder_ = std::move(r.value());
  last_dir_ = dir;
  connections_ = pipeline::connect_recorder(*context_.session, *recorder_);
  connect(recorder_.get(), &acquisition::SessionRecorder::stopped, this, &RecordPanel::on_stopped, Qt::QueuedConnection);
  if (!context_.session->is_capturing()) context_.session->start_capturing();
  name_->setEnabled(false);
  notes_->setEnabled(false);
  record_->setText(tr("Stop recording"));
  refresh_timer_.start();
  refresh();
  emit recordingChanged(true);
  return Status::success();
}

Status RecordPanel::stop_recording() {
  if (!recorder_) return Status::success();
  for (const auto& c : connections_) QObject::disconnect(c);
  connections_.clear();
  const Status s = recorder_->stop();
  const auto st = recorder_->stats();
  recorder_.reset();
  refresh_timer_.stop();
  name_->setEnabled(true);
  notes_->setEnabled(true);
  name_->setText(default_session_name());
  record_->setText(tr("Record"));
  indicator_->clear();
  indicator_->setStyleSheet("");
  status_->setText(s ? tr("saved %1: %2 pairs, %3 force samples, %4 dropped, %5")
                           .arg(QString::fromStdString(last_dir_))
                           .arg(st.pairs_written)
                           .arg(st.force_samples_written)
                           .arg(st.pairs_dropped)
                           .arg(size_text(st.bytes_on_disk))
                     : QString::fromStdString(s.error()));
  emit recordingChanged(false);
  return s;
}

void RecordPanel::on_stopped(const QString& reason) {
  // The recorder ended by itself (disk): close it and keep the reason on screen.
  (void)stop_recording();
  status_->setText(reason);
  status_->setStyleSheet("color: #c62828; font-weight: bold;");
}

void RecordPanel::refresh() {
  if (!recorder_) {
    if (status_->text().isEmpty())
      status_->setText(tr("not recording; sessions go to %1").arg(QString::fromStdString(context_.folder)));
    return;
  }
  const auto st = recorder_->stats();
  indicator_->setText(tr("\u25CF REC"));
  indicator_->setStyleSheet("color: #d32f2f; font-weight: bold;");
  status_->setStyleSheet(st.pairs_dropped > 0 ? "color: #c62828;" : "");
  status_->setText(tr("%1  %2 pairs  %3 on disk  %4 free  %5 dropped")
                       .arg(elapsed_text(st.elapsed_s))
                       .arg(st.pairs_written)
                       .arg(size_text(st.bytes_on_disk))
                       .arg(st.free_bytes ? size_text(*st.free_bytes) : tr("?"))
                       .arg(st.pairs_dropped));
}

}  // namespace palpation::gui

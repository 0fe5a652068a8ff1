#pragma once
// Record / Stop recording: a session name and notes, the elapsed time, the size on disk and
// the free space, the pairs dropped by the encoder, and a red REC indicator while it runs.
// The recorder (acquisition::SessionRecorder) runs on its own thread, fed straight from the
// capture threads; this panel only starts/stops it and polls its counters (4 Hz).

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <acquisition/session_recorder.h>

#include <QMetaObject>
#include <QTimer>
#include <QWidget>

#include <functional>
#include <memory>
#include <string>
#include <vector>

class QLabel;
class QLineEdit;
class QPushButton;

namespace palpation::gui {

struct RecordPanelContext {
  acquisition::CaptureSession* session = nullptr;
  // Devices, fps and force rate for session.json (pipeline::recording_metadata, taken before
  // the devices moved into the capture session).
  hal::session::SessionMetadata metadata;
  const acquisition::RigDevices* rig = nullptr;             // the sim rig's calibration
  std::string calibration_file;                             // copied in when set
  std::string folder;                                       // sessions go into folder/NAME
  std::shared_ptr<const Clock> clock;
};

class RecordPanel final : public QWidget {
  Q_OBJECT

 public:
  RecordPanel(RecordPanelContext context, QWidget* parent = nullptr);
  ~RecordPanel() override;  // stops a recording (the session is closed as complete)

  bool recording() const { return recorder_ != nullptr; }
  // Starts recording into folder/name (capturing starts if it was not); the one-line error.
  Status start_recording();
  Status stop_recording();
  acquisition::SessionRecorder* recorder() const { return recorder_.get(); }
  QPushButton* record_button() const { return record_; }
  QLineEdit* name_edit() const { return name_; }
  QLineEdit* notes_edit() const { return notes_; }
  QLabel* status_label() const { return status_; }
  QLabel* indicator() const { return indicator_; }
  std::string last_session_dir() const { return last_dir_; }
  // The devices changed (Capture > Devices...): what the next recording writes into session.json.
  void set_metadata(hal::session::SessionMetadata metadata) { context_.metadata = std::move(metadata); }

 signals:
  void recordingChanged(bool recording);

 private:
  void refresh();
  void on_stopped(const QString& reason);

  RecordPanelContext context_;
  std::unique_ptr<acquisition::SessionRecorder> recorder_;
  std::vector<QMetaObject::Connection> connections_;
  QPushButton* record_ = nullptr;
  QLineEdit* name_ = nullptr;
  QLineEdit* notes_ = nullptr;
  QLabel* indicator_ = nullptr;
  QLabel* status_ = nullptr;
  QTimer refresh_timer_;
  std::string last_dir_;
};

// "session-20261217-221500" (local wall time): the default name of a new recording.
QString default_session_name();

}  // namespace palpation::gui

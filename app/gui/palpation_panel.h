#pragma once
// Palpation panel (docs/gui.md): "Analyze session..." runs the same stiffness analysis as
// `palpation analyze --session DIR` (cli/analyze_session.h) on a worker thread, shows the
// outcome in one line (points, contrast, group means, regions) or the one-line error, and
// publishes the stiffness map for the overlays (right-eye output, right view).

#include <stiffness/overlay.h>

#include <QFutureWatcher>
#include <QString>
#include <QWidget>

#include <optional>
#include <string>

class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QPushButton;
class QSpinBox;

namespace palpation::gui {

// What a worker run hands back: either error (non-empty) or the map and its summary. Plain
// data, so no exception and no library object crosses the thread.
struct PalpationOutcome {
  std::string error;
  stiffness::StiffnessMap map;   // in the session's left image
  double mean_disparity_px = 0;  // NaN when the track has no disparity
  int points = 0;                // presses found (rejected ones included)
  int grouped = 0;               // presses with a usable feature
  bool contrast = false;
  int regions = 0;
  std::string summary;           // one line for the panel
};

// The published map: the analysis's map plus the left -> right shift it needs.
struct PublishedStiffnessMap {
  stiffness::StiffnessMap left;  // coordinates in the left image
  double mean_disparity_px = 0;  // NaN: unknown (the overlay is not moved)
};

class PalpationPanel final : public QWidget {
  Q_OBJECT

 public:
  explicit PalpationPanel(QWidget* parent = nullptr);

  double target_force_n() const;
  void set_target_force_n(double n);
  bool busy() const { return watcher_.isRunning(); }
  QString result_text() const;
  bool has_map() const { return published_.has_value(); }
  const std::optional<PublishedStiffnessMap>& published_map() const { return published_; }
  const std::optional<PalpationOutcome>& last_outcome() const { return outcome_; }

 public slots:
  // Starts the analysis of session folder `dir` (ignored while one is running).
  void analyzeSession(const QString& dir);
  void chooseSession();

 signals:
  void analysisFinished(bool ok);
  // A new map (after a successful analysis) or none (after a failed one).
  void stiffnessMapChanged();

 private:
  void on_finished();

  QPushButton* analyze_ = nullptr;
  QDoubleSpinBox* target_ = nullptr;
  QComboBox* feature_ = nullptr;
  QSpinBox* k_ = nullptr;
  QLabel* result_ = nullptr;
  QFutureWatcher<PalpationOutcome> watcher_;
  QString running_dir_;
  std::optional<PalpationOutcome> outcome_;
  std::optional<PublishedStiffnessMap> published_;
};

}  // namespace palpation::gui

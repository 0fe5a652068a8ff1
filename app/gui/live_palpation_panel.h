#pragma once
// Live palpation panel (docs/gui.md): one table row per press as the live pipeline finds it
// (time, image position, peak force, d_max, depth at the target, HC K, n, lambda, group,
// flags), the grouping state ("no contrast yet" until the points separate), the force-depth
// plot of the points (thesis fig. 2.25), Reset map, and the table (CSV, the columns of
// `palpation analyze`'s points.csv) and the map (PNG) exported.

#include <core/result.h>
#include <pipeline/live_pipeline.h>

#include <QWidget>

#include <functional>
#include <memory>

class QLabel;
class QPushButton;
class QTableWidget;

namespace palpation::gui {

class LivePalpationPanel final : public QWidget {
  Q_OBJECT

 public:
  explicit LivePalpationPanel(QWidget* parent = nullptr);

  // The image the exported map is drawn on (the latest rectified left frame).
  void set_canvas_provider(std::function<cv::Mat()> provider) { canvas_ = std::move(provider); }
  int row_count() const;
  QString cell(int row, int column) const;  // columns as header_labels()
  static QStringList header_labels();
  QString status_text() const;
  const std::shared_ptr<const pipeline::PalpationSnapshot>& snapshot() const { return snapshot_; }
  Status export_csv(const QString& path) const;
  Status export_png(const QString& path) const;

 public slots:
  void show_snapshot(const std::shared_ptr<const palpation::pipeline::PalpationSnapshot>& snapshot);

 signals:
  void resetRequested();

 private:
  void choose_csv();
  void choose_png();

  QLabel* status_ = nullptr;
  QTableWidget* table_ = nullptr;
  QLabel* plot_ = nullptr;
  QPushButton* reset_ = nullptr;
  QPushButton* export_csv_ = nullptr;
  QPushButton* export_png_ = nullptr;
  std::shared_ptr<const pipeline::PalpationSnapshot> snapshot_;
  std::function<cv::Mat()> canvas_;
};

}  // namespace palpation::gui

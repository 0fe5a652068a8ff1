#include "gui/live_palpation_panel.h"

#include "gui/frame_image.h"

#include <stiffness/overlay.h>
#include <stiffness/report.h>

#include <opencv2/imgcodecs.hpp>

#include <QFileDialog>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QPixmap>
#include <QPushButton>
#include <QTableWidget>
#include <QVBoxLayout>

#include <locale>
#include <cmath>
#include <fstream>

namespace palpation::gui {

namespace st = palpation::stiffness;

QStringList LivePalpationPanel::header_labels() {
  return {"#", "t [s]", "u [px]", "v [px]", "peak [N]", "d_max [mm]", "depth@target [mm]", "HC K", "HC n",
          "HC lambda", "group", "flags", "elastic@target [mm]"};
}

LivePalpationPanel::LivePalpationPanel(QWidget* parent) : QWidget(parent) {
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  auto* left = new QVBoxLayout;
  auto* bar = new QHBoxLayout;
  status_ = new QLabel(tr("Live map: no points yet (track the tool, then press)"), this);
  QFont b = status_->font();
  b.setBold(true);
  status_->setFont(b);
  status_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);  // its text must not re-lay out the window
  reset_ = new QPushButton(tr("Reset map"), this);
  export_csv_ = new QPushButton(tr("Export table..."), this);
  export_png_ = new QPushButton(tr("Export map..."), this);
  bar->addWidget(status_, 1);
  bar->addWidget(reset_);
  bar->addWidget(export_csv_);
  bar->addWidget(export_png_);
  left->addLayout(bar);
  table_ = new QTableWidget(0, header_labels().size(), this);
  table_->setHorizontalHeaderLabels(header_labels());
  table_->verticalHeader()->setVisible(false);
  table_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  // Widths fitted once to the first row: ResizeToContents would re-measure every row on every
  // update, a cost on the GUI thread that grows with the session.
  table_->horizontalHeader()->setSectionResizeMode(QHeaderView::Interactive);
  table_->horizontalHeader()->setStretchLastSection(true);
  table_->setMinimumHeight(120);
  left->addWidget(table_, 1);
  layout->addLayout(left, 3);
  plot_ = new QLabel(this);
  plot_->setMinimumSize(300, 200);
  plot_->setAlignment(Qt::AlignCenter);
  plot_->setText(tr("force-depth curves appear here"));
  layout->addWidget(plot_, 2);
  connect(reset_, &QPushButton::clicked, this, &LivePalpationPanel::resetRequested);
  connect(export_csv_, &QPushButton::clicked, this, &LivePalpationPanel::choose_csv);
  connect(export_png_, &QPushButton::clicked, this, &LivePalpationPanel::choose_png);
  export_csv_->setEnabled(false);
  export_png_->setEnabled(false);
}

int LivePalpationPanel::row_count() const { return table_->rowCount(); }

QString LivePalpationPanel::cell(int row, int column) const {
  const auto* item = table_->item(row, column);
  return item ? item->text() : QString();
}

QString LivePalpationPanel::status_text() const { return status_->text(); }

void LivePalpationPanel::show_snapshot(const std::shared_ptr<const pipeline::PalpationSnapshot>& snap) {
  snapshot_ = snap;
  const st::PalpationAnalysis* a = snap ? snap->analysis.get() : nullptr;
  const int n = a ? static_cast<int>(a->points.size()) : 0;
  const int had = table_->rowCount();
  table_->setRowCount(n);
  auto num = [](double v, int d) { return std::isfinite(v) ? QString::number(v, 'f', d) : QString(); };
  for (int i = 0; i < n; ++i) {
    const auto& p = a->points[static_cast<std::size_t>(i)];
    const QStringList cells = {QString::number(p.press.index),
                               num(p.press.t_contact_s, 2),
                               num(p.press.contact_px.x, 1),
                               num(p.press.contact_px.y, 1),
                               num(p.press.peak_force_n, 2),
                               num(p.d_max_mm, 2),
                               num(p.depth_at_target_mm, 2),
                               p.hc.ok() ? num(p.hc.k, 3) : QString(),
                               p.hc.ok() ? num(p.hc.n, 2) : QString(),
                               p.hc.ok() ? num(p.hc.lambda, 4) : QString(),
                               QString::fromUtf8(st::to_string(p.cls)),
                               QString::fromStdString(st::point_flags(p)),
                               num(p.elastic_depth_mm, 2)};
    for (int c = 0; c < cells.size(); ++c) {
      // Earlier rows change only where the regrouping moved them: update the text in place.
      QTableWidgetItem* item = table_->item(i, c);
      if (!item) {
        item = new QTableWidgetItem;
        table_->setItem(i, c, item);
      }
      if (item->text() != cells[c]) item->setText(cells[c]);
      if (c == 10) item->setForeground(p.cls == st::StiffnessClass::Stiff ? QColor(200, 30, 30)
                                       : p.cls == st::StiffnessClass::Soft ? QColor(30, 90, 200)
                                                                           : QColor(120, 120, 120));
    }
  }
  if (n > had) {  // once per new press, not per frame
    table_->resizeColumnsToContents();
    table_->scrollToBottom();
  }
  if (!a || n == 0) {
    status_->setText(tr("Live map: no points yet (track the tool, then press)"));
    status_->setStyleSheet("");
    plot_->setText(tr("force-depth curves appear here"));
  } else {
    const QString regions = QString::number(a->regions.regions.size());
    status_->setText(a->contrast() ? tr("Live map: %1 points, stiffness contrast, %2 stiff region(s) - %3")
                                         .arg(n)
                                         .arg(regions, QString::fromStdString(a->message))
                                   : tr("Live map: %1 points, no contrast yet - %2").arg(n).arg(QString::fromStdString(a->message)));
    status_->setStyleSheet(a->contrast() ? "color: #2e7d32;" : "color: #555;");
    if (!snap->force_depth_plot.empty())  // drawn on the pipeline's worker, only scaled here
      plot_->setPixmap(QPixmap::fromImage(to_qimage(snap->force_depth_plot))
                           .scaled(plot_->size(), Qt::KeepAspectRatio, Qt::FastTransformation));
  }
  export_csv_->setEnabled(n > 0);
  export_png_->setEnabled(n > 0);
}

Status LivePalpationPanel::export_csv(const QString& path) const {
  if (!snapshot_ || !snapshot_->analysis) return Status::failure("no points to export yet");
  std::ofstream f(path.toStdString(), std::ios::binary);
  f.imbue(std::locale::classic());
  f << st::points_csv(*snapshot_->analysis);
  if (!f) return Status::failure(path.toStdString() + ": cannot write");
  return Status::success();
}

Status LivePalpationPanel::export_png(const QString& path) const {
  if (!snapshot_ || !snapshot_->analysis) return Status::failure("no map to export yet");
  cv::Mat canvas = canvas_ ? canvas_() : cv::Mat();
  if (canvas.empty()) canvas = cv::Mat(snapshot_->map.image_size, CV_8UC3, cv::Scalar(60, 60, 60));
  cv::Mat img = canvas.clone();
  st::OverlayOptions ov;
  ov.draw_rectangle = true;
  st::draw_stiffness_overlay(img, snapshot_->map, ov);
  bool ok = false;
  try {
    ok = cv::imwrite(path.toStdString(), img);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) return Status::failure(path.toStdString() + ": cannot write the PNG");
  return Status::success();
}

void LivePalpationPanel::choose_csv() {
  const QString path = QFileDialog::getSaveFileName(this, tr("Export table"), "points.csv", tr("CSV (*.csv)"));
  if (path.isEmpty()) return;
  if (Status s = export_csv(path); !s) status_->setText(QString::fromStdString(s.error()));
}

void LivePalpationPanel::choose_png() {
  const QString path = QFileDialog::getSaveFileName(this, tr("Export map"), "map.png", tr("PNG (*.png)"));
  if (path.isEmpty()) return;
  if (Status s = export_png(path); !s) status_->setText(QString::fromStdString(s.error()));
}

}  // namespace palpation::gui

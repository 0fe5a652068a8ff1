#include "gui/palpation_panel.h"

#include <pipeline/session_analysis.h>

#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QSpinBox>
#include <QVBoxLayout>
#include <QtConcurrent/QtConcurrentRun>

#include <algorithm>
#include <cmath>
#include <exception>
#include <locale>
#include <sstream>

namespace palpation::gui {
namespace {

namespace st = palpation::stiffness;

// Runs on the worker thread: everything is caught here, the GUI gets plain data.
PalpationOutcome run_analysis(const std::string& dir, const st::AnalysisOptions& options) {
  PalpationOutcome out;
  try {
    auto r = pipeline::analyze_session(dir, options);
    if (!r) {
      out.error = r.error();
      return out;
    }
    const st::PalpationAnalysis& a = r->analysis;
    out.map = st::make_stiffness_map(a);
    out.mean_disparity_px = r->mean_disparity_px;
    out.points = static_cast<int>(a.points.size());
    for (const auto& p : a.points) out.grouped += p.used() ? 1 : 0;
    out.contrast = a.contrast();
    out.regions = static_cast<int>(a.regions.regions.size());
    std::ostringstream s;
    s.imbue(std::locale::classic());  // the same text as the CLI's, whatever the C++ global locale
    s.precision(3);
    s << out.points << " points (" << out.grouped << " grouped); contrast: " << (out.contrast ? "yes" : "no");
    if (!a.grouping.groups.empty()) {
      s << "; group means (" << st::to_string(a.feature) << "):";
      for (const auto& g : a.grouping.groups) s << " " << st::to_string(g.cls) << " " << g.mean;
    }
    s << "; " << out.regions << (out.regions == 1 ? " region" : " regions");
    out.summary = s.str();
  } catch (const std::exception& e) {
    out.error = std::string("analysis failed: ") + e.what();
  } catch (...) {
    out.error = "analysis failed: unknown error";
  }
  return out;
}

}  // namespace

PalpationPanel::PalpationPanel(QWidget* parent) : QWidget(parent) {
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  analyze_ = new QPushButton(tr("Analyze session..."), this);
  target_ = new QDoubleSpinBox(this);
  target_->setRange(0.1, 100.0);
  target_->setDecimals(1);
  target_->setSuffix(tr(" N"));
  target_->setValue(8.0);
  target_->setToolTip(tr("force the operator aimed for"));
  feature_ = new QComboBox(this);
  feature_->addItems({"elastic_depth", "depth", "dmax", "hc_k", "hc_depth"});
  feature_->setToolTip(tr("grouping feature: elastic depth at the target force (independent of the loading speed and peak), depth on the loading curve at the target force, maximum depth, Hunt-Crossley K, Hunt-Crossley depth at the target"));
  k_ = new QSpinBox(this);
  k_->setRange(2, 8);
  k_->setValue(2);
  k_->setToolTip(tr("number of stiffness groups"));
  result_ = new QLabel(tr("no session analysed"), this);
  result_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  layout->addWidget(analyze_);
  layout->addWidget(new QLabel(tr("target"), this));
  layout->addWidget(target_);
  layout->addWidget(new QLabel(tr("feature"), this));
  layout->addWidget(feature_);
  layout->addWidget(new QLabel(tr("k"), this));
  layout->addWidget(k_);
  layout->addWidget(result_, 1);
  connect(analyze_, &QPushButton::clicked, this, &PalpationPanel::chooseSession);
  connect(&watcher_, &QFutureWatcher<PalpationOutcome>::finished, this, &PalpationPanel::on_finished);
}

double PalpationPanel::target_force_n() const { return target_->value(); }
void PalpationPanel::set_target_force_n(double n) { target_->setValue(n); }
QString PalpationPanel::result_text() const { return result_->text(); }

void PalpationPanel::chooseSession() {
  const QString dir = QFileDialog::getExistingDirectory(this, tr("Session folder"));
  if (!dir.isEmpty()) analyzeSession(dir);
}

void PalpationPanel::analyzeSession(const QString& dir) {
  if (watcher_.isRunning()) return;
  // The same options as `palpation analyze` (app/cli/cmd_analyze.cpp).
  st::AnalysisOptions opt;
  opt.segmentation.target_force_n = target_->value();
  st::parse_feature(feature_->currentText().toStdString(), opt.feature);
  opt.kmeans.k = k_->value();
  opt.contrast.homogeneous_cv = -1;  // per-feature default
  running_dir_ = dir;
  analyze_->setEnabled(false);
  result_->setText(tr("analysing %1 ...").arg(dir));
  watcher_.setFuture(QtConcurrent::run(run_analysis, dir.toStdString(), opt));
}

void PalpationPanel::on_finished() {
  outcome_ = watcher_.result();
  analyze_->setEnabled(true);
  const bool ok = outcome_->error.empty();
  if (ok) {
    result_->setStyleSheet(QString());
    result_->setText(QString::fromStdString(outcome_->summary));
    published_ = PublishedStiffnessMap{outcome_->map, outcome_->mean_disparity_px};
  } else {
    result_->setStyleSheet("color: #c62828;");
    result_->setText(QString::fromStdString(outcome_->error));
    published_.reset();
  }
  emit stiffnessMapChanged();
  emit analysisFinished(ok);
}

}  // namespace palpation::gui

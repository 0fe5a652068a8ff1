// palpation-workstation: the GUI. Qt's own options (-platform, ...) are taken first.
#include "gui/control_bar.h"
#include "gui/main_window.h"
#include "gui/palpation_panel.h"
#include "gui/right_eye_output.h"
#include "gui/workstation_options.h"

#include <pipeline/process_memory.h>
#include <pipeline/track_csv.h>

#include <QApplication>
#include <QImage>
#include <QTimer>

#include <clocale>
#include <cmath>
#include <iostream>

namespace {

// Pairing and cadence figures over the run, for --print-stats.
struct PairStats {
  long long pairs = 0;
  long long with_force = 0;
  double force_offset_sum_s = 0.0;
  double force_offset_max_s = 0.0;
  double last_left_s = std::nan("");
};

}  // namespace

int main(int argc, char** argv) {
  QApplication app(argc, argv);
  QApplication::setApplicationName("palpation-workstation");
  // Qt adopts the user's locale (setlocale(LC_ALL, "")); numbers in options and files must
  // read and write the same in every locale (the GUI formats its labels through QString).
  std::setlocale(LC_NUMERIC, "C");
  std::vector<std::string> args;
  for (int i = 1; i < QApplication::arguments().size(); ++i) args.push_back(QApplication::arguments()[i].toStdString());
  auto options = palpation::gui::parse_workstation_options(args);
  if (!options) {
    std::cerr << "palpation-workstation: " << options.error() << "\n";
    return 2;
  }
  if (options->help) {
    std::cout << palpation::gui::workstation_usage();
    return 0;
  }
  auto clock = std::make_shared<palpation::MonotonicClock>();
  // A session folder named for the devices is replayed by the session player (File > Open
  // session...), not by replay cameras behind the 30 ms capture rounds: those decode inline
  // in the grabber threads and decode every frame they skip, which on a loaded machine fell
  // to about one frame per second (docs/gui.md). The capture session keeps the simulated rig.
  {
    namespace acq = palpation::acquisition;
    auto l = acq::parse_camera_name(options->devices.camera_left);
    if (l && l->kind == acq::DeviceKind::Session) {
      auto r = acq::parse_camera_name(options->devices.camera_right);
      auto f = acq::parse_force_name(options->devices.force);
      const bool same = r && r->kind == acq::DeviceKind::Session && r->path == l->path && f &&
                        (options->devices.force == "none" || (f->kind == acq::DeviceKind::Session && f->path == l->path));
      if (!same) {
        std::cerr << "palpation-workstation: a session folder replays as a whole: give the same folder for "
                     "--camera-left, --camera-right and --force (or --force none), or use --open-session DIR\n";
        return 2;
      }
      if (options->open_session.empty()) options->open_session = l->path;
      const auto sim = options->devices.sim;
      options->devices = acq::DeviceSelection{};
      options->devices.sim = sim;
    }
  }
  if (!options->open_session.empty()) options->autostart = false;
  auto devices = palpation::acquisition::make_rig_devices(options->devices, clock);
  if (!devices) {
    std::cerr << "palpation-workstation: " << devices.error() << "\n";
    return 2;
  }
  palpation::gui::MainWindowOptions wo;
  wo.autostart = options->autostart;
  wo.target_force_n = options->target_force_n;
  wo.right_eye_screen = options->right_eye_screen;
  wo.calibration_file = options->calibration_file;
  wo.focus = options->focus;
  wo.rectified = options->rectified;
  wo.show_stiffness_map = options->show_stiffness_map;
  wo.safety_max_n = options->safety_max_n;
  wo.live_out = options->live_out;
  wo.show_right_eye_window = options->show_right_eye;
  wo.measure_gui = options->print_stats;
  wo.selection = options->devices;
  wo.record_folder = options->record_folder;
  wo.open_session = options->open_session;
  palpation::gui::MainWindow window(std::move(*devices), clock, wo);
  window.resize(1400, 1000);
  window.show();
  if (options->click)  // exactly what a left click at that rectified-left pixel does
    window.click_rectified(QPointF(options->click->px.x, options->click->px.y), options->click->at_time_s);
  if (!options->analyze_session.empty())
    window.palpation_panel()->analyzeSession(QString::fromStdString(options->analyze_session));

  PairStats stats;
  QObject::connect(&window.session(), &palpation::acquisition::CaptureSession::pairReady, &window,
                   [&stats](const palpation::hal::StereoPair& p) {
                     ++stats.pairs;
                     if (p.force) {
                       ++stats.with_force;
                       const double d = std::abs(p.force->time_s - p.time_s());
                       stats.force_offset_sum_s += d;
                       stats.force_offset_max_s = std::max(stats.force_offset_max_s, d);
                     }
                   });
  if (!options->screenshot_file.empty()) {
    const QString file = QString::fromStdString(options->screenshot_file);
    const double scale = options->screenshot_scale;
    QTimer::singleShot(static_cast<int>(options->screenshot_after_s * 1000), &window, [&window, file, scale] {
      QImage shot = window.grab().toImage();
      if (scale != 1.0) shot = shot.scaledToWidth(static_cast<int>(shot.width() * scale), Qt::SmoothTransformation);
      // An 8-bit palette keeps the documentation PNG small; the UI is mostly flat colour.
      if (scale != 1.0) shot = shot.convertToFormat(QImage::Format_Indexed8, Qt::DiffuseDither);
      if (!shot.save(file)) std::cerr << "palpation-workstation: cannot write screenshot " << file.toStdString() << "\n";
      if (window.right_eye_output()->isVisible()) {  // FILE.png -> FILE_right_eye.png
        QString eye_file = file;
        eye_file.insert(eye_file.endsWith(".png", Qt::CaseInsensitive) ? eye_file.size() - 4 : eye_file.size(), "_right_eye");
        QImage eye = window.right_eye_output()->grab().toImage();
        if (scale != 1.0) {
          eye = eye.scaledToWidth(static_cast<int>(eye.width() * scale), Qt::SmoothTransformation);
          eye = eye.convertToFormat(QImage::Format_Indexed8, Qt::DiffuseDither);
        }
        if (!eye.save(eye_file)) std::cerr << "palpation-workstation: cannot write screenshot " << eye_file.toStdString() << "\n";
      }
      QApplication::quit();
    });
  }
  // Memory at 5 s (buffers grown) and at the end: flat over a long run (docs/live.md).
  double rss_start_mb = std::nan("");
  QTimer::singleShot(5000, &window, [&rss_start_mb] { rss_start_mb = palpation::pipeline::resident_memory_mb(); });
  if (options->quit_after_s > 0) QTimer::singleShot(static_cast<int>(options->quit_after_s * 1000), &app, &QApplication::quit);
  int rc = app.exec();
  const double rss_end_mb = palpation::pipeline::resident_memory_mb();
  const auto display = window.display_stats();
  if (palpation::Status live = window.finish_live(); !live) {  // stops capturing; writes --live-out
    std::cerr << "palpation-workstation: " << live.error() << "\n";
    rc = 1;
  }
  if (options->print_stats) {
    const auto c = window.session().counters();
    auto ms = [](double s) { return std::isfinite(s) ? s * 1000.0 : std::nan(""); };
    std::cout << "rounds=" << c.rounds << "\npairs=" << c.pairs << "\nlate_rounds=" << c.late_rounds
              << "\nincomplete_rounds=" << c.incomplete_rounds << "\nunpaired_left=" << c.unpaired_left
              << "\nunpaired_right=" << c.unpaired_right << "\ndropped_left=" << c.dropped_left
              << "\ndropped_right=" << c.dropped_right << "\nforce_samples=" << c.force_samples
              << "\nforce_serial_gaps=" << c.force_serial_gaps << "\npairs_without_force=" << c.pairs_without_force
              << "\nperiod_mean_ms=" << ms(c.period_mean_s) << "\nperiod_jitter_rms_ms=" << ms(c.period_jitter_rms_s)
              << "\nperiod_jitter_max_ms=" << ms(c.period_jitter_max_s) << "\nskew_last_ms=" << ms(c.skew_last_s)
              << "\nskew_max_abs_ms=" << ms(c.skew_max_abs_s)
              << "\nforce_pair_offset_mean_ms="
              << (stats.with_force ? ms(stats.force_offset_sum_s / stats.with_force) : std::nan(""))
              << "\nforce_pair_offset_max_ms=" << ms(stats.force_offset_max_s) << "\n"
              << palpation::pipeline::stats_text(window.live_pipeline().stats());
    std::cout << palpation::pipeline::latency_text("right_eye_from_timestamp", display.right_eye_from_timestamp)
              << palpation::pipeline::latency_text("right_eye_from_pipeline", display.right_eye_from_pipeline)
              << palpation::pipeline::latency_text("gui_stall", display.gui_stall);
    std::cout << "rss_start_mb=" << palpation::pipeline::format_fixed(rss_start_mb, 1)
              << "\nrss_end_mb=" << palpation::pipeline::format_fixed(rss_end_mb, 1) << "\n";
    std::cout << "live_frames_shown=" << display.frames_shown << "\nlive_frames_coalesced=" << display.frames_coalesced
              << "\n";
    // Which calibration the window uses and whether it loaded (the package test checks that the
    // installed programs find their own data).
    std::cout << "calibration_file=" << options->calibration_file
              << "\ncalibration_error=" << window.calibration_error().toStdString() << "\n";
  }
  return rc;
}

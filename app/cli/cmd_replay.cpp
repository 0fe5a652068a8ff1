// palpation replay: a recorded session through the workstation's live pipeline, headless:
// the SessionPlayer paces the pairs (or not, with --fast), the pipeline tracks from the
// click, finds the presses and grows the map, and its files are written to --out. Each
// submission waits for the pipeline to take it in, so no pair is skipped and two replays of
// one session with the same options write byte-identical files.
#include "cli/commands.h"
#include "cli/qt_app.h"

#include <acquisition/session_player.h>
#include <pipeline/live_pipeline.h>
#include <pipeline/track_csv.h>
#include <tracking/calibration_io.h>

#include <QCoreApplication>

#include <clocale>
#include <cmath>
#include <locale>
#include <memory>
#include <mutex>
#include <optional>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

const std::vector<OptionSpec>& specs() {
  static const std::vector<OptionSpec> s = {
      {"speed", "X", "replay at X times the recorded speed (0.25 .. 4; default 1)", false},
      {"fast", "", "as fast as possible (the recorded timing is not held)", false},
      {"from", "T", "start at the first pair at or after T s (session clock)", false},
      {"to", "T", "end at the last pair at or before T s", false},
      {"click", "X,Y@S", "tool tip at rectified-left pixel (X,Y), applied on the first pair at or after S s", false},
      {"out", "DIR", "folder for track.csv, palpation_log.csv, points.csv, summary.json, map.png", true},
      {"calib", "FILE", "stereo calibration (default: the session's calibration.yaml)", false},
      {"target-force", "N", "target force of the presses (default 8 N)", false},
      {"quiet", "", "no progress lines", false},
      {"print-stats", "", "print the player's and the pipeline's counters and latencies (key=value)", false},
  };
  return s;
}



// The first and last positions whose left time lies in [from_s, to_s]; false when none does.
bool set_range(const std::vector<hal::session::FrameRecord>& frames, double from_s, double to_s,
               acquisition::SessionPlayerOptions& po) {
  po.first_position = -1;
  po.last_position = -1;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const double t = frames[i].t_left_s;
    if (po.first_position < 0 && t >= from_s) po.first_position = static_cast<std::int64_t>(i);
    if (t <= to_s) po.last_position = static_cast<std::int64_t>(i);
  }
  return po.first_position >= 0 && po.last_position >= po.first_position;
}

// What the pipeline and the player answer on their threads, read after the replay.
struct ReplayAnswers {
  std::mutex mutex;
  std::optional<std::pair<bool, std::string>> click;  // the click's outcome and message
  std::string player_error;                           // the first one
};

// The player feeds the pipeline directly on its pacer thread, waiting for the pipeline after
// each submission: back-pressure, no skips, the same worker batches every run.
void connect_player(acquisition::SessionPlayer& player, pipeline::LivePipeline& live, ReplayAnswers& answers) {
  pipeline::LivePipeline* p = &live;
  QObject::connect(p, &pipeline::LivePipeline::clickFinished, p,
                   [&answers](bool ok, const QString& msg) {
                     std::lock_guard<std::mutex> lock(answers.mutex);
                     answers.click = {ok, msg.toStdString()};
                   },
                   Qt::DirectConnection);
  QObject::connect(&player, &acquisition::SessionPlayer::forceSamples, p,
                   [p](const std::vector<hal::ForceSample>& s) {
                     p->submit_force(s);
                     p->wait_until_idle();
                   },
                   Qt::DirectConnection);
  QObject::connect(&player, &acquisition::SessionPlayer::pairReady, p,
                   [p](const hal::StereoPair& pair) {
                     p->submit_pair(pair);
                     p->wait_until_idle();
                   },
                   Qt::DirectConnection);
  QObject::connect(&player, &acquisition::SessionPlayer::playerError, p,
                   [&answers](const QString& msg) {
                     std::lock_guard<std::mutex> lock(answers.mutex);
                     if (answers.player_error.empty()) answers.player_error = msg.toStdString();
                   },
                   Qt::DirectConnection);
}

// --print-stats: the player's counters and timing, one key=value per line.
std::string player_stats_text(const acquisition::SessionPlayerStats& ps) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "player_pairs=" << ps.pairs_emitted << "\nplayer_force_samples=" << ps.force_samples_emitted
    << "\nplayer_late_pairs=" << ps.late_pairs << "\nplayer_resyncs=" << ps.resyncs
    << "\nplayer_decode_errors=" << ps.decode_errors << "\nplayer_timing_error_p50_ms=" << pipeline::format_fixed(ps.timing_error_p50_ms, 3)
    << "\nplayer_timing_error_p99_ms=" << pipeline::format_fixed(ps.timing_error_p99_ms, 3)
    << "\nplayer_timing_error_max_ms=" << pipeline::format_fixed(ps.timing_error_max_ms, 3)
    << "\nplayer_decode_ms_p50=" << pipeline::format_fixed(ps.decode_ms_p50, 3) << "\n";
  return o.str();
}

}  // namespace

int run_replay(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis = "DIR [--speed X | --fast] [--from T --to T] [--click X,Y@S] [--calib FILE] --out DIR2";
  auto args = Args::parse(argv, specs());
  if (!args) {
    err << "palpation replay: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("replay", synopsis,
                 "Replays a session folder through the live pipeline of the workstation and palpation live (tracking\n"
                 "from --click, presses as they end, the growing map) and writes its files. At --speed the recorded\n"
                 "timing is held (pairs emitted at their recorded times); --fast does not wait. No pair is skipped in\n"
                 "either mode, and two replays with the same options give byte-identical files.",
                 specs());
    return 0;
  }
  const auto fail = [&](const std::string& msg, int code) {
    err << "palpation replay: " << msg << "\n";
    return code;
  };
  if (args->positional().empty()) return fail("missing the session folder (palpation replay DIR --out DIR2)", 2);
  if (args->positional().size() > 1) return fail("unexpected argument '" + args->positional()[1] + "'", 2);
  const std::string dir = args->positional().front();
  if (args->has("speed") && args->flag("fast")) return fail("--speed and --fast exclude each other", 2);
  auto speed = args->get_double("speed", 1.0, 0.25, 4.0);
  if (!speed) return fail(speed.error(), 2);
  auto target = args->get_double("target-force", 8.0, 0.1, 100.0);
  if (!target) return fail(target.error(), 2);
  std::optional<pipeline::ClickSpec> click;
  if (args->has("click")) {
    auto c = pipeline::parse_click_spec(*args->get("click"));
    if (!c) return fail(c.error(), 2);
    click = *c;
  }
  auto session = hal::session::SessionReader::open(dir);
  if (!session) return fail(session.error(), 2);
  const auto& frames = (*session)->frames();
  if (frames.empty()) return fail(dir + ": the session has no replayable pairs", 2);
  auto from = args->get_double("from", -1e300, -1e300, 1e300);
  if (!from) return fail(from.error(), 2);
  auto to = args->get_double("to", 1e300, -1e300, 1e300);
  if (!to) return fail(to.error(), 2);
  if (args->has("from") && args->has("to") && !(*from < *to))
    return fail("--from " + *args->get("from") + " must be before --to " + *args->get("to"), 2);
  acquisition::SessionPlayerOptions po;
  po.as_fast = args->flag("fast");
  po.speed = *speed;
  po.start_paused = true;
  if (!set_range(frames, *from, *to, po))
    return fail("no pair of " + dir + " lies in the range --from/--to (" + pipeline::format_fixed(frames.front().t_left_s, 3) + " .. " +
                    pipeline::format_fixed(frames.back().t_left_s, 3) + " s)",
                2);
  std::optional<tracking::StereoCalibration> calib;
  if (const std::string calib_path = args->get_or("calib", (*session)->calibration_path()); !calib_path.empty()) {
    auto c = tracking::load_calibration(calib_path);
    if (!c) return fail((args->has("calib") ? "--calib " : "") + calib_path + ": " + c.error(), 2);
    calib = *c;
  } else if (click) {
    return fail("--click needs a stereo calibration: the session has none (give --calib FILE)", 2);
  }

  const auto app = core_app_if_none();  // Qt wants one for its threads

  auto clock = std::make_shared<MonotonicClock>();
  pipeline::LivePipelineOptions lo;
  lo.output_dir = *args->get("out");
  lo.palpation.analysis.segmentation.target_force_n = *target;
  lo.palpation.analysis.contrast.homogeneous_cv = -1;  // per-feature default, as palpation analyze / live
  lo.compose_right_eye = false;                         // nobody looks at it here
  auto live = std::make_unique<pipeline::LivePipeline>(calib, clock, lo);
  if (Status o = live->output_status(); !o) return fail(o.error(), 2);

  auto player = std::make_unique<acquisition::SessionPlayer>(*session, po, clock);
  ReplayAnswers answers;
  connect_player(*player, *live, answers);
  if (click) live->request_click(click->px, click->at_time_s);
  player->play();

  const bool quiet = args->flag("quiet");
  const std::int64_t total = po.last_position - po.first_position + 1;
  for (;;) {
    if (player->wait_until_finished(1.0)) break;
    if (!quiet) {
      const std::int64_t done = player->position() - po.first_position + 1;
      err << "replay: " << std::max<std::int64_t>(done, 0) << "/" << total << " pairs ("
          << (100 * std::max<std::int64_t>(done, 0) / total) << " %)\n";
    }
  }
  player->stop();
  const auto ps = player->stats();
  const Status finished = live->finish();
  const auto stats = live->stats();
  if (!finished) return fail(finished.error(), 1);
  {
    std::lock_guard<std::mutex> lock(answers.mutex);
    if (click && !answers.click)
      return fail("--click " + *args->get("click") + ": no pair at or after that time in the replayed range", 2);
    if (click && !answers.click->first) return fail("--click " + *args->get("click") + ": " + answers.click->second, 2);
    if (!answers.player_error.empty()) err << "palpation replay: warning: " << answers.player_error << "\n";
  }
  const auto snap = live->snapshot();
  const auto* a = snap->analysis.get();
  out << stats.pairs_processed << " pairs (" << stats.pairs_tracked_ok << " tracked ok, " << stats.pairs_skipped
      << " skipped); " << (a ? a->points.size() : 0) << " presses; " << (a ? a->message : std::string("no presses found"))
      << "; " << (a ? a->regions.regions.size() : 0) << " regions -> " << lo.output_dir << "\n";
  if (args->flag("print-stats")) out << player_stats_text(ps) << pipeline::stats_text(stats);
  return 0;
}

}  // namespace palpation::cli

// palpation export: cuts a time range out of a session into a new session folder
// (docs/session-format.md): the stereo pairs whose left time is in [from, to], decoded and
// re-encoded pixel-exact with the same codec and colour, with their recorded frame numbers,
// times and force serials; the force samples in the range; calibration.yaml; the
// annotations on exported frames (renumbered to their new video positions); the rest of
// session.json's metadata. Truth files (truth_*.csv/png of simulated sessions) are left out.

#include <pipeline/command_line.h>
#include "cli/commands.h"
#include "cli/import_export_common.h"

#include <pipeline/track_csv.h>

#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

namespace palpation::cli {

namespace fs = std::filesystem;

namespace {

const std::vector<OptionSpec> kSpecs = {
    {"from", "T", "start of the range, seconds on the session clock (the frames.csv times), inclusive", true},
    {"to", "T", "end of the range, inclusive; must be after --from", true},
    {"out", "DIR", "session folder to create (must not exist, or be empty)", true},
};

constexpr std::size_t kForceChunk = 4096;

Result<double> time_option(const Args& args, const char* name) {
  const std::string v = *args.get(name);
  double t = 0.0;
  if (!numbers::parse_double(v, t)) return Result<double>::failure(std::string("--") + name + ": '" + v + "' is not a number");
  return t;
}

bool same_folder(const fs::path& a, const fs::path& b) {
  std::error_code ec1, ec2;
  const fs::path ca = fs::weakly_canonical(fs::absolute(a), ec1);
  const fs::path cb = fs::weakly_canonical(fs::absolute(b), ec2);
  return !ec1 && !ec2 && ca == cb;
}

struct ExportError {
  int code = 1;
  std::string message;
};

// The pairs whose left time lies in [from_s, to_s]: their positions, and each one's new position.
struct ExportRange {
  std::vector<std::int64_t> positions;
  std::map<std::int64_t, std::int64_t> new_position;
};

ExportRange pairs_in_range(const std::vector<hal::session::FrameRecord>& frames, double from_s, double to_s) {
  ExportRange r;
  for (std::size_t p = 0; p < frames.size(); ++p) {
    const double t = frames[p].t_left_s;
    if (t >= from_s && t <= to_s) {
      r.new_position[static_cast<std::int64_t>(p)] = static_cast<std::int64_t>(r.positions.size());
      r.positions.push_back(static_cast<std::int64_t>(p));
    }
  }
  return r;
}

// The session's metadata for the cut: it starts at from_s; the annotations on exported frames,
// renumbered; no truth files (they cover the whole run).
hal::session::SessionMetadata cut_metadata(const hal::session::SessionMetadata& whole, double from_s,
                                           const ExportRange& range) {
  hal::session::SessionMetadata m = whole;
  m.start_time_s = std::max(from_s, m.start_time_s);  // where the cut starts on the session clock
  if (m.scenario) m.scenario->truth_files.clear();    // not copied (see --help)
  m.templates.clear();
  m.palpated_points.clear();
  for (auto t : whole.templates)
    if (auto it = range.new_position.find(t.frame); it != range.new_position.end()) {
      t.frame = it->second;
      m.templates.push_back(t);
    }
  for (auto p : whole.palpated_points)
    if (auto it = range.new_position.find(p.frame); it != range.new_position.end()) {
      p.frame = it->second;
      m.palpated_points.push_back(p);
    }
  return m;
}

// Writes the force samples with from_s <= time_s <= to_s (streamed: force.csv is in time
// order) and the pairs at `positions`, re-encoded, into `dir`.
std::optional<ExportError> write_cut(const std::shared_ptr<const hal::session::SessionReader>& session,
                                     const fs::path& dir, const hal::session::SessionWriterOptions& wo, double from_s,
                                     double to_s, const std::vector<std::int64_t>& positions,
                                     std::int64_t& force_written) {
  auto writer = hal::session::SessionWriter::create(dir.string(), wo);
  if (!writer) return ExportError{1, writer.error()};
  hal::session::ForceCursor cursor(session);
  if (Status s = cursor.seek_after(std::nextafter(from_s, -std::numeric_limits<double>::infinity())); !s)
    return ExportError{1, s.error()};
  for (std::vector<hal::ForceSample> chunk;; chunk.clear()) {
    if (Status s = cursor.read_until(to_s, chunk, kForceChunk); !s) return ExportError{1, s.error()};
    if (chunk.empty()) break;
    if (Status s = (*writer)->write_force(chunk); !s) return ExportError{1, s.error()};
    force_written += static_cast<std::int64_t>(chunk.size());
  }
  const auto& frames = session->frames();
  hal::session::SessionVideoReader left(session, hal::SourceId::Left);
  hal::session::SessionVideoReader right(session, hal::SourceId::Right);
  for (std::int64_t p : positions) {
    auto l = left.read(p);
    if (!l) return ExportError{1, l.error()};
    auto r = right.read(p);
    if (!r) return ExportError{1, r.error()};
    const auto& rec = frames[static_cast<std::size_t>(p)];
    hal::StereoPair pair;
    pair.index = rec.frame;
    pair.left = {*l, rec.t_left_s, rec.frame, hal::SourceId::Left};
    pair.right = {*r, rec.t_right_s, rec.frame, hal::SourceId::Right};
    if (rec.force_serial) {
      hal::ForceSample paired;  // the writer records only its serial
      paired.serial = *rec.force_serial;
      pair.force = paired;
    }
    if (Status s = (*writer)->write_pair(pair); !s) return ExportError{1, s.error()};
  }
  if (Status s = (*writer)->close(); !s) return ExportError{1, s.error()};
  return std::nullopt;
}

}  // namespace

int run_export(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto fail = [&](int code, const std::string& msg) {
    err << "palpation export: " << msg << "\n";
    return code;
  };
  auto args = Args::parse(argv, kSpecs);
  if (!args) return fail(2, args.error());
  if (args->help_requested()) {
    out << usage("export", "DIR --from T --to T --out DIR2",
                 "Cuts the time range [T_from, T_to] out of session DIR into a new session DIR2: the stereo\n"
                 "pairs whose left time is in the range (decoded and re-encoded pixel-exact with the same\n"
                 "codec and colour, keeping their recorded frame numbers, times and force serials), the\n"
                 "force samples in the range, calibration.yaml, the annotations on exported frames\n"
                 "(renumbered to their new positions) and the other session.json metadata (devices, fps,\n"
                 "force rate, scenario). Ground-truth files of simulated sessions (truth_*.csv, truth_*.png)\n"
                 "are NOT copied: they cover the whole run; regenerate them with the scenario's\n"
                 "`palpation simulate` command if needed.",
                 kSpecs);
    return 0;
  }
  if (args->positional().size() != 1)
    return fail(2, "expected one session folder, got " + std::to_string(args->positional().size()) + " arguments");
  const std::string dir = args->positional().front();
  auto from = time_option(*args, "from");
  if (!from) return fail(2, from.error());
  auto to = time_option(*args, "to");
  if (!to) return fail(2, to.error());
  if (!(*from < *to))
    return fail(2, "--from " + *args->get("from") + " must be before --to " + *args->get("to"));
  auto out_dir = io::check_new_out_dir(*args->get("out"));
  if (!out_dir) return fail(2, out_dir.error());
  if (same_folder(*out_dir, dir)) return fail(2, "--out: " + out_dir->string() + " is the session being exported");

  auto opened = hal::session::SessionReader::open(dir);
  if (!opened) return fail(2, opened.error());
  std::shared_ptr<const hal::session::SessionReader> session = *opened;
  const auto& frames = session->frames();

  const ExportRange range = pairs_in_range(frames, *from, *to);
  const auto& positions = range.positions;
  if (positions.empty()) {
    std::string span = frames.empty() ? "it has no pairs"
                                      : "its pairs are at " + numbers::format_round_trip(frames.front().t_left_s) + " .. " +
                                            numbers::format_round_trip(frames.back().t_left_s) + " s";
    return fail(2, dir + ": no stereo pairs with left time in [" + *args->get("from") + ", " + *args->get("to") +
                       "] (" + span + ")");
  }
  std::string calib_text;
  if (const std::string cp = session->calibration_path(); !cp.empty()) {
    auto text = io::read_text_file(cp);
    if (!text) return fail(2, text.error());
    calib_text = *text;
  }
  hal::session::SessionWriterOptions wo;
  wo.metadata = cut_metadata(session->metadata(), *from, range);
  wo.calibration_yaml = calib_text;
  const auto& m = wo.metadata;

  auto partial = io::make_partial_dir(*out_dir);
  if (!partial) return fail(2, partial.error());
  const auto t_start = std::chrono::steady_clock::now();
  std::int64_t force_written = 0;
  std::optional<ExportError> failure = write_cut(session, *partial, wo, *from, *to, positions, force_written);
  if (!failure)
    if (Status s = io::publish(*partial, *out_dir); !s) failure = ExportError{1, s.error()};
  if (failure) {
    std::error_code ec;
    fs::remove_all(*partial, ec);
    return fail(failure->code, failure->message);
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const std::string secs = pipeline::format_fixed(wall_s, 2);  // not the process locale
  const auto& first = frames[static_cast<std::size_t>(positions.front())];
  const auto& last = frames[static_cast<std::size_t>(positions.back())];
  out << "wrote " << out_dir->string() << ": " << positions.size() << " pairs (frames " << first.frame << " .. "
      << last.frame << ", " << numbers::format_round_trip(first.t_left_s) << " .. " << numbers::format_round_trip(last.t_left_s)
      << " s), " << force_written << " force samples, " << m.templates.size() << " templates, "
      << m.palpated_points.size() << " palpated points in " << secs << " s\n";
  return 0;
}

}  // namespace palpation::cli

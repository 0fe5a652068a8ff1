// palpation info DIR [--json]: what a session folder holds (docs/session-format.md).

#include <pipeline/command_line.h>
#include "cli/commands.h"

#include <core/numbers.h>
#include <hal/session/json.h>
#include <hal/session/session_reader.h>

#include <cmath>
#include <cstdio>
#include <ostream>

namespace palpation::cli {

namespace {

const std::vector<OptionSpec> kSpecs = {
    {"json", "", "print one JSON object (keys: frames, duration_s, force_samples, dropped_left, dropped_right, "
                 "truncated, ...)", false},
};

hal::json::Value summary_json(const hal::session::SessionReader& r) {
  using hal::json::Value;
  const auto s = r.summary();
  const auto& m = r.metadata();
  Value j = Value::object();
  j["frames"] = static_cast<long long>(s.frames);
  j["duration_s"] = s.duration_s;
  j["force_samples"] = static_cast<long long>(s.force_samples);
  j["dropped_left"] = static_cast<long long>(s.dropped_left);
  j["dropped_right"] = static_cast<long long>(s.dropped_right);
  j["truncated"] = s.truncated;
  j["complete"] = m.complete;
  j["format_version"] = m.format_version;
  j["fps"] = s.fps;
  j["force_rate_hz"] = s.force_rate_hz;
  j["measured_force_rate_hz"] = s.measured_force_rate_hz;  // null when unknown
  j["width"] = m.video.width;
  j["height"] = m.video.height;
  j["color"] = m.video.color;
  j["codec"] = m.video.codec;
  j["video_frames_left"] = static_cast<long long>(r.video_frames(hal::SourceId::Left));
  j["video_frames_right"] = static_cast<long long>(r.video_frames(hal::SourceId::Right));
  j["left_camera"] = m.left_camera;
  j["right_camera"] = m.right_camera;
  j["force_sensor"] = m.force_sensor;
  j["calibration"] = m.calibration_file.empty() ? Value() : Value(m.calibration_file);
  j["created_utc"] = m.created_utc;
  j["start_time_s"] = r.frames().empty() ? Value() : Value(r.frames().front().time_s());
  j["templates"] = static_cast<long long>(m.templates.size());
  j["palpated_points"] = static_cast<long long>(m.palpated_points.size());
  if (m.scenario) {
    j["scenario"] = m.scenario->name;
    j["tumor"] = m.scenario->tumor.empty() ? Value() : Value(m.scenario->tumor);
    j["seed"] = static_cast<unsigned long long>(m.scenario->seed);
    j["seconds"] = m.scenario->seconds;
    Value files = Value::array();
    for (const auto& f : m.scenario->truth_files) files.push_back(f);
    j["truth_files"] = files;
  } else {
    j["scenario"] = Value();
    j["seed"] = Value();
  }
  Value warnings = Value::array();
  for (const auto& w : r.warnings()) warnings.push_back(w);
  j["warnings"] = warnings;
  return j;
}

std::string num(double v, int digits = 3) {
  if (!std::isfinite(v)) return "unknown";
  return numbers::format_fixed(v, digits);  // '.' whatever the locale
}

void print_human(const hal::session::SessionReader& r, std::ostream& out) {
  const auto s = r.summary();
  const auto& m = r.metadata();
  auto line = [&](const char* key, const std::string& value) {
    std::string k = key;
    out << k << ":" << std::string(k.size() < 16 ? 16 - k.size() : 1, ' ') << value << "\n";
  };
  line("session", r.dir());
  line("state", s.truncated ? "TRUNCATED (the recording did not end cleanly)" : "complete");
  line("frames", std::to_string(s.frames) + " stereo pairs, " + std::to_string(m.video.width) + "x" +
                     std::to_string(m.video.height) + (m.video.color ? " BGR " : " grey ") + m.video.codec + " at " +
                     num(s.fps, 2) + " fps");
  line("duration_s", num(s.duration_s));
  line("force_samples", std::to_string(s.force_samples) + " (nominal " + num(s.force_rate_hz, 0) +
                            " Hz, measured " + num(s.measured_force_rate_hz, 1) + " Hz)");
  line("dropped", "left " + std::to_string(s.dropped_left) + ", right " + std::to_string(s.dropped_right));
  line("devices", "left " + m.left_camera + ", right " + m.right_camera + ", force " +
                      (m.force_sensor.empty() ? std::string("none") : m.force_sensor));
  line("calibration", m.calibration_file.empty() ? "none" : m.calibration_file);
  line("created", m.created_utc);
  line("annotations", std::to_string(m.templates.size()) + " templates, " + std::to_string(m.palpated_points.size()) +
                          " palpated points");
  if (m.scenario) {
    std::string sc = m.scenario->name;
    if (!m.scenario->tumor.empty()) sc += " (tumor " + m.scenario->tumor + ")";
    sc += ", seed " + std::to_string(m.scenario->seed) + ", " + num(m.scenario->seconds, 2) + " s";
    line("scenario", sc);
    std::string files;
    for (const auto& f : m.scenario->truth_files) files += (files.empty() ? "" : ", ") + f;
    line("truth", files.empty() ? "none" : files);
  }
  for (const auto& w : r.warnings()) line("warning", w);
}

}  // namespace

int run_info(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto args = Args::parse(argv, kSpecs);
  if (!args) {
    err << "palpation info: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("info", "DIR [--json]", "Prints what a session folder holds.", kSpecs);
    return 0;
  }
  if (args->positional().size() != 1) {
    err << "palpation info: expected one session folder, got " << args->positional().size() << " arguments\n";
    return 2;
  }
  auto reader = hal::session::SessionReader::open(args->positional().front());
  if (!reader) {
    err << "palpation info: " << reader.error() << "\n";
    return 2;
  }
  if (args->flag("json")) out << hal::json::dump(summary_json(**reader), 2);
  else print_human(**reader, out);
  return 0;
}

}  // namespace palpation::cli

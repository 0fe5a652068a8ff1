#include <hal/session/session_format.h>

#include <core/csv.h>
#include <core/numbers.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <optional>
#include <sstream>
#include <system_error>

namespace palpation::hal::session {

std::string segment_file_name(SourceId eye, int segment) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%05d.mkv", eye == SourceId::Right ? "right" : "left", segment);
  return buf;
}

namespace {

// Member lookups that tolerate a missing key (older writers) but not a wrong type. Every
// key looked up is known; unknown() is an object of the members never looked up.
class Fields {
 public:
  Fields(const json::Value& obj, std::string where) : obj_(obj), where_(std::move(where)) {}
  const std::string& error() const { return error_; }
  bool ok() const { return error_.empty(); }

  void number(const char* key, double& out) {
    const json::Value* v = get(key);
    if (!v) return;
    if (!v->is_number()) return bad(key, "a number");
    out = v->get<double>();
  }
  template <typename Int>
  void integer(const char* key, Int& out, long long min = std::numeric_limits<long long>::min()) {
    const json::Value* v = get(key);
    if (!v) return;
    long long max = std::numeric_limits<long long>::max();
    if constexpr (std::numeric_limits<Int>::is_signed) {
      max = static_cast<long long>(std::numeric_limits<Int>::max());
      min = std::max(min, static_cast<long long>(std::numeric_limits<Int>::min()));
    } else {
      if constexpr (sizeof(Int) < sizeof(long long)) max = static_cast<long long>(std::numeric_limits<Int>::max());
      min = std::max(min, 0LL);
    }
    if (!v->is_number_integer()) return bad(key, "an integer");
    const bool huge = v->is_number_unsigned() && v->get<std::uint64_t>() > static_cast<std::uint64_t>(max);
    const long long value = huge ? max : v->get<long long>();
    if (huge || value < min || value > max)
      return bad(key, ("an integer in " + std::to_string(min) + ".." + std::to_string(max)).c_str());
    out = static_cast<Int>(value);
  }
  void string(const char* key, std::string& out) {
    const json::Value* v = get(key);
    if (!v) return;
    if (!v->is_string()) return bad(key, "a string");
    out = v->get<std::string>();
  }
  void boolean(const char* key, bool& out) {
    const json::Value* v = get(key);
    if (!v) return;
    if (!v->is_boolean()) return bad(key, "true or false");
    out = v->get<bool>();
  }
  // A key this build knows but reads elsewhere (or not at all).
  const json::Value* known(const char* key) {
    known_.emplace_back(key);
    return json::find(obj_, key);
  }
  // A known member that must be an object (or array); nullptr when missing or null.
  const json::Value* object(const char* key) { return container(key, json::Value::value_t::object, "an object"); }
  const json::Value* array(const char* key) { return container(key, json::Value::value_t::array, "an array"); }

  // The members whose keys were never looked up, in file order; null when none.
  json::Value unknown() const {
    json::Value out;
    for (const auto& [key, value] : obj_.items()) {
      bool is_known = false;
      for (const auto& k : known_) is_known = is_known || k == key;
      if (!is_known) out[key] = value;
    }
    return out;
  }

 private:
  const json::Value* container(const char* key, json::Value::value_t type, const char* what) {
    const json::Value* v = get(key);
    if (!v) return nullptr;
    if (v->type() != type) {
      bad(key, what);
      return nullptr;
    }
    return v;
  }
  const json::Value* get(const char* key) {
    const json::Value* v = known(key);
    return v && !v->is_null() ? v : nullptr;
  }
  void bad(const char* key, const std::string& what) {
    if (error_.empty()) error_ = "session.json: " + where_ + key + " must be " + what;
  }
  const json::Value& obj_;
  std::string where_;
  std::string error_;
  std::vector<std::string> known_;
};

// Appends the members of `extra` (an object, or null) whose keys `obj` does not have yet.
void append_unknown(json::Value& obj, const json::Value& extra) {
  if (!extra.is_object()) return;
  for (const auto& [key, value] : extra.items())
    if (!json::find(obj, key)) obj[key] = value;
}

}  // namespace

bool UnknownMembers::empty() const {
  auto none = [](const json::Value& v) { return !v.is_object() || v.empty(); };
  for (const json::Value* v : {&top, &devices, &calibration, &video, &counts, &scenario, &annotations})
    if (!none(*v)) return false;
  for (const auto& v : templates)
    if (!none(v)) return false;
  for (const auto& v : palpated_points)
    if (!none(v)) return false;
  return true;
}

json::Value to_json(const SessionMetadata& m) {
  const UnknownMembers& u = m.unknown;
  json::Value j = json::Value::object();
  j["format_version"] = m.format_version;
  j["complete"] = m.complete;
  j["created_utc"] = m.created_utc;
  if (!m.name.empty()) j["name"] = m.name;
  if (!m.notes.empty()) j["notes"] = m.notes;
  j["start_time_s"] = m.start_time_s;
  j["fps"] = m.fps;
  j["force_rate_hz"] = m.force_rate_hz;
  json::Value& dev = j["devices"];
  dev = json::Value::object();
  dev["left_camera"] = m.left_camera;
  dev["right_camera"] = m.right_camera;
  dev["force_sensor"] = m.force_sensor;
  append_unknown(dev, u.devices);
  json::Value& cal = j["calibration"];
  cal = json::Value::object();
  cal["file"] = m.calibration_file.empty() ? json::Value() : json::Value(m.calibration_file);
  append_unknown(cal, u.calibration);
  json::Value& v = j["video"];
  v = json::Value::object();
  v["codec"] = m.video.codec;
  v["container"] = m.video.container;
  v["width"] = m.video.width;
  v["height"] = m.video.height;
  v["color"] = m.video.color;
  v["frames_per_segment"] = m.video.frames_per_segment;
  v["left_pattern"] = "left_%05d.mkv";
  v["right_pattern"] = "right_%05d.mkv";
  append_unknown(v, u.video);
  json::Value& counts = j["counts"];
  counts = json::Value::object();
  counts["frames"] = static_cast<long long>(m.frames);
  counts["force_samples"] = static_cast<long long>(m.force_samples);
  counts["dropped_left"] = static_cast<long long>(m.dropped_left);
  counts["dropped_right"] = static_cast<long long>(m.dropped_right);
  append_unknown(counts, u.counts);
  if (m.scenario) {
    json::Value& s = j["scenario"];
    s = json::Value::object();
    s["name"] = m.scenario->name;
    s["tumor"] = m.scenario->tumor.empty() ? json::Value() : json::Value(m.scenario->tumor);
    s["seed"] = static_cast<unsigned long long>(m.scenario->seed);
    s["seconds"] = m.scenario->seconds;
    if (m.scenario->force_offset_s != 0.0) s["force_offset_s"] = m.scenario->force_offset_s;
    json::Value files = json::Value::array();
    for (const auto& f : m.scenario->truth_files) files.push_back(f);
    s["truth_files"] = files;
    append_unknown(s, u.scenario);
  }
  json::Value& ann = j["annotations"];
  ann = json::Value::object();
  json::Value templates = json::Value::array();
  for (std::size_t i = 0; i < m.templates.size(); ++i) {
    const TemplateAnnotation& t = m.templates[i];
    json::Value o = json::Value::object();
    o["frame"] = static_cast<long long>(t.frame);
    o["eye"] = t.eye;
    o["x_px"] = t.x_px;
    o["y_px"] = t.y_px;
    o["width_px"] = t.width_px;
    o["height_px"] = t.height_px;
    o["label"] = t.label;
    if (i < u.templates.size()) append_unknown(o, u.templates[i]);
    templates.push_back(o);
  }
  ann["templates"] = templates;
  json::Value points = json::Value::array();
  for (std::size_t i = 0; i < m.palpated_points.size(); ++i) {
    const PalpatedPointAnnotation& p = m.palpated_points[i];
    json::Value o = json::Value::object();
    o["frame"] = static_cast<long long>(p.frame);
    o["x_px"] = p.x_px;
    o["y_px"] = p.y_px;
    o["label"] = p.label;
    if (i < u.palpated_points.size()) append_unknown(o, u.palpated_points[i]);
    points.push_back(o);
  }
  ann["palpated_points"] = points;
  append_unknown(ann, u.annotations);
  append_unknown(j, u.top);
  return j;
}

namespace {

// format_version: an integer from 1 to this build's.
Status read_format_version(const json::Value& j, SessionMetadata& m) {
  const json::Value* ver = json::find(j, "format_version");
  if (!ver || !ver->is_number_integer()) return Status::failure("session.json: missing integer format_version");
  const std::string version_text = json::dump(*ver, 0);
  if (ver->is_number_unsigned() ? ver->get<std::uint64_t>() > static_cast<std::uint64_t>(kFormatVersion)
                                : ver->get<long long>() > kFormatVersion)
    return Status::failure("session.json: format_version " + version_text + " is newer than this build supports (" +
                           std::to_string(kFormatVersion) + "); use a newer palpation");
  if (ver->get<long long>() < 1) return Status::failure("session.json: invalid format_version " + version_text);
  m.format_version = static_cast<int>(ver->get<long long>());
  return Status::success();
}

Status read_video(const json::Value& v, SessionMetadata& m) {
  Fields f(v, "video.");
  f.string("codec", m.video.codec);
  f.string("container", m.video.container);
  f.integer("width", m.video.width);
  f.integer("height", m.video.height);
  f.boolean("color", m.video.color);
  f.integer("frames_per_segment", m.video.frames_per_segment);
  f.known("left_pattern");   // always left_%05d.mkv / right_%05d.mkv in this version
  f.known("right_pattern");
  if (!f.ok()) return Status::failure(f.error());
  if (m.video.frames_per_segment < 1) return Status::failure("session.json: video.frames_per_segment must be >= 1");
  if (m.video.width < 1 || m.video.height < 1) return Status::failure("session.json: video.width/height must be positive");
  m.unknown.video = f.unknown();
  return Status::success();
}

Status read_scenario(const json::Value& s, SessionMetadata& m) {
  ScenarioRecord rec;
  Fields f(s, "scenario.");
  f.string("name", rec.name);
  f.string("tumor", rec.tumor);
  f.integer("seed", rec.seed, 0);
  f.number("seconds", rec.seconds);
  f.number("force_offset_s", rec.force_offset_s);
  if (!f.ok()) return Status::failure(f.error());
  if (const json::Value* tf = f.array("truth_files"))
    for (const auto& e : *tf) {
      if (!e.is_string()) return Status::failure("session.json: scenario.truth_files must be an array of strings");
      rec.truth_files.push_back(e.get<std::string>());
    }
  if (!f.ok()) return Status::failure(f.error());
  m.unknown.scenario = f.unknown();
  m.scenario = rec;
  return Status::success();
}

// One annotations.NAME[] array: each entry an object whose fields `read` takes, its unknown
// members kept index-matched.
template <typename Entry, typename Read>
Status read_annotation_entries(Fields& annotations, const char* name, std::vector<Entry>& entries,
                               std::vector<json::Value>& unknown, Read read) {
  const json::Value* array = annotations.array(name);
  if (!array) return Status::success();
  const std::string where = std::string("annotations.") + name + "[]";
  for (const auto& e : *array) {
    if (!e.is_object()) return Status::failure("session.json: " + where + " entries must be objects");
    Entry entry;
    Fields f(e, where + ".");
    read(f, entry);
    if (!f.ok()) return Status::failure(f.error());
    entries.push_back(entry);
    unknown.push_back(f.unknown());
  }
  return Status::success();
}

Status read_annotations(const json::Value& a, SessionMetadata& m) {
  UnknownMembers& u = m.unknown;
  Fields af(a, "annotations.");
  Status st = read_annotation_entries(af, "templates", m.templates, u.templates, [](Fields& f, TemplateAnnotation& ta) {
    f.integer("frame", ta.frame);
    f.string("eye", ta.eye);
    f.number("x_px", ta.x_px);
    f.number("y_px", ta.y_px);
    f.integer("width_px", ta.width_px);
    f.integer("height_px", ta.height_px);
    f.string("label", ta.label);
  });
  if (!st) return st;
  st = read_annotation_entries(af, "palpated_points", m.palpated_points, u.palpated_points,
                               [](Fields& f, PalpatedPointAnnotation& pa) {
                                 f.integer("frame", pa.frame);
                                 f.number("x_px", pa.x_px);
                                 f.number("y_px", pa.y_px);
                                 f.string("label", pa.label);
                               });
  if (!st) return st;
  if (!af.ok()) return Status::failure(af.error());
  u.annotations = af.unknown();
  return Status::success();
}

}  // namespace

Result<SessionMetadata> metadata_from_json(const json::Value& j) {
  using R = Result<SessionMetadata>;
  if (!j.is_object()) return R::failure("session.json: not a JSON object");
  SessionMetadata m;
  if (Status st = read_format_version(j, m); !st) return R::failure(st.error());
  UnknownMembers& u = m.unknown;
  Fields top(j, "");
  top.known("format_version");
  top.boolean("complete", m.complete);
  top.string("created_utc", m.created_utc);
  top.string("name", m.name);
  top.string("notes", m.notes);
  top.number("start_time_s", m.start_time_s);
  top.number("fps", m.fps);
  top.number("force_rate_hz", m.force_rate_hz);
  if (!top.ok()) return R::failure(top.error());
  if (!(m.fps > 0.0)) return R::failure("session.json: fps must be positive");

  if (const json::Value* d = top.object("devices")) {
    Fields f(*d, "devices.");
    f.string("left_camera", m.left_camera);
    f.string("right_camera", m.right_camera);
    f.string("force_sensor", m.force_sensor);
    if (!f.ok()) return R::failure(f.error());
    u.devices = f.unknown();
  }
  if (const json::Value* c = top.object("calibration")) {
    Fields f(*c, "calibration.");
    f.string("file", m.calibration_file);
    if (!f.ok()) return R::failure(f.error());
    u.calibration = f.unknown();
  }
  const json::Value* v = top.object("video");
  if (!top.ok()) return R::failure(top.error());
  if (!v) return R::failure("session.json: missing video object");
  if (Status st = read_video(*v, m); !st) return R::failure(st.error());
  if (const json::Value* c = top.object("counts")) {
    Fields f(*c, "counts.");
    f.integer("frames", m.frames, 0);
    f.integer("force_samples", m.force_samples, 0);
    f.integer("dropped_left", m.dropped_left, 0);
    f.integer("dropped_right", m.dropped_right, 0);
    if (!f.ok()) return R::failure(f.error());
    u.counts = f.unknown();
  }
  if (const json::Value* s = top.object("scenario"))
    if (Status st = read_scenario(*s, m); !st) return R::failure(st.error());
  if (const json::Value* a = top.object("annotations"))
    if (Status st = read_annotations(*a, m); !st) return R::failure(st.error());
  if (!top.ok()) return R::failure(top.error());
  u.top = top.unknown();
  return m;
}

Result<SessionMetadata> parse_session_json(const std::string& text) {
  auto doc = json::parse(text);
  if (!doc) return Result<SessionMetadata>::failure(std::string(kSessionJson) + ": " + doc.error());
  return metadata_from_json(*doc);
}

namespace {

// %.10g when that reads back to the same double, else %.17g; "" for NaN/inf (no value).
std::string fmt(double d) {
  if (!std::isfinite(d)) return "";
  char buf[40];
  auto r = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::general, 10);
  double back = 0.0;
  std::from_chars(buf, r.ptr, back);
  if (back != d) r = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::general, 17);
  return std::string(buf, r.ptr);
}

using csv::quote;
using numbers::parse_double;
using numbers::parse_int64;
using numbers::parse_uint64;

// Row parsers; errors without the file name (the callers add "frames.csv: " or
// "frames.csv line N: ").
Result<FrameRecord> frames_row(const std::string& line) {
  using R = Result<FrameRecord>;
  const auto f = csv::split(line);
  if (f.size() != 4) return R::failure("expected 4 fields, got " + std::to_string(f.size()));
  FrameRecord r;
  if (!parse_int64(f[0], r.frame)) return R::failure("bad frame " + quote(f[0]));
  if (!parse_double(f[1], r.t_left_s)) return R::failure("bad t_left_s " + quote(f[1]));
  if (!parse_double(f[2], r.t_right_s)) return R::failure("bad t_right_s " + quote(f[2]));
  if (!f[3].empty()) {
    std::uint64_t serial = 0;
    if (!parse_uint64(f[3], serial)) return R::failure("bad force_serial " + quote(f[3]));
    r.force_serial = serial;
  }
  return r;
}

Result<ForceSample> force_row(const std::string& line) {
  using R = Result<ForceSample>;
  const auto f = csv::split(line);
  if (f.size() != 9) return R::failure("expected 9 fields, got " + std::to_string(f.size()));
  ForceSample s;
  if (!parse_double(f[0], s.time_s)) return R::failure("bad time_s " + quote(f[0]));
  if (!parse_uint64(f[1], s.serial)) return R::failure("bad serial " + quote(f[1]));
  static const char* wl_names[] = {"wl1_nm", "wl2_nm", "wl3_nm", "wl4_nm"};
  for (int i = 0; i < 4; ++i) {
    const std::string_view field = f[static_cast<std::size_t>(2 + i)];
    double& wl = s.wavelength_nm[static_cast<std::size_t>(i)];
    if (field.empty()) wl = std::numeric_limits<double>::quiet_NaN();  // peak lost
    else if (!parse_double(field, wl)) return R::failure(std::string("bad ") + wl_names[i] + " " + quote(field));
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (f[6].empty() && f[7].empty() && f[8].empty()) {
    s.fx_n = s.fy_n = s.f_n = nan;
    s.force_valid = false;
    return s;
  }
  if (!parse_double(f[6], s.fx_n)) return R::failure("bad fx_n " + quote(f[6]));
  if (!parse_double(f[7], s.fy_n)) return R::failure("bad fy_n " + quote(f[7]));
  if (!parse_double(f[8], s.f_n)) return R::failure("bad f_n " + quote(f[8]));
  s.force_valid = true;
  return s;
}

template <typename Row>
Result<Row> with_file(Result<Row> r, const char* file) {
  if (r) return r;
  return Result<Row>::failure(std::string(file) + ": " + r.error());
}

// The shared line loop of parse_frames_csv / parse_force_csv and scan_force_csv: reads
// `in` line by line (never the whole file at once) and hands each good row, with the byte
// offset of its line, to on_row. `check(row, previous)` returns an error (without the file
// name) or "" for a row that parsed.
template <typename Row, typename ParseFn, typename CheckFn, typename RowFn>
Result<CsvScan> scan_table(std::istream& in, const char* file, const char* header, ParseFn parse, CheckFn check,
                           RowFn on_row) {
  using R = Result<CsvScan>;
  CsvScan scan;
  std::uint64_t offset = 0;
  std::size_t line_no = 0;
  const std::string name = file;
  std::optional<Row> previous;
  std::string line;
  // A row that does not parse is an error unless it is the file's last line (a kill's tail):
  // held until the next line shows whether it was.
  std::string pending_error;
  while (std::getline(in, line)) {
    const bool complete_line = !in.eof();
    const std::uint64_t line_offset = offset;
    offset += line.size() + (complete_line ? 1 : 0);
    ++line_no;
    if (!pending_error.empty()) return R::failure(pending_error);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1) {
      if (line != header) return R::failure(name + " line 1: header is " + quote(line) + ", expected '" + header + "'");
      scan.end_offset = offset;
      continue;
    }
    if (line.empty() && complete_line) {
      scan.end_offset = offset;
      continue;
    }
    auto row = parse(line);
    if (!complete_line) {
      ++scan.dropped_tail;  // cut short by a kill
      continue;
    }
    const std::string where = name + " line " + std::to_string(line_no) + ": ";
    if (!row) {
      pending_error = where + row.error();
      ++scan.dropped_tail;  // unless another line follows
      continue;
    }
    if (previous)
      if (std::string e = check(*row, *previous); !e.empty()) return R::failure(where + e);
    on_row(*row, line_offset, line_no);
    previous = std::move(*row);
    ++scan.rows;
    scan.end_offset = offset;
  }
  if (in.bad()) return R::failure(name + ": read error after line " + std::to_string(line_no));
  if (line_no == 0) return R::failure(name + ": empty file (no header)");
  return scan;
}

template <typename Row, typename ParseFn, typename CheckFn>
Result<CsvTable<Row>> parse_table(const std::string& text, const char* file, const char* header, ParseFn parse,
                                  CheckFn check) {
  CsvTable<Row> table;
  std::istringstream in(text);
  auto scan = scan_table<Row>(in, file, header, parse, check,
                              [&](const Row& r, std::uint64_t, std::size_t) { table.rows.push_back(r); });
  if (!scan) return Result<CsvTable<Row>>::failure(scan.error());
  table.dropped_tail = scan->dropped_tail;
  return table;
}

std::string backwards(const char* column, double t, double previous) {
  return std::string(column) + " " + fmt(t) + " goes backwards (previous row " + fmt(previous) + ")";
}

}  // namespace

std::string frames_csv_row(const FrameRecord& r) {
  std::string s = std::to_string(r.frame) + "," + fmt(r.t_left_s) + "," + fmt(r.t_right_s) + ",";
  if (r.force_serial) s += std::to_string(*r.force_serial);
  return s;
}

std::string force_csv_row(const ForceSample& s) {
  std::string row = fmt(s.time_s) + "," + std::to_string(s.serial);
  for (double wl : s.wavelength_nm) row += "," + fmt(wl);
  // An invalid force is an empty field, never a 0 that reads as a measurement.
  if (s.force_valid) row += "," + fmt(s.fx_n) + "," + fmt(s.fy_n) + "," + fmt(s.f_n);
  else row += ",,,";
  return row;
}

Result<FrameRecord> parse_frames_csv_row(const std::string& line) { return with_file(frames_row(line), kFramesCsv); }
Result<ForceSample> parse_force_csv_row(const std::string& line) { return with_file(force_row(line), kForceCsv); }

Result<CsvTable<FrameRecord>> parse_frames_csv(const std::string& text) {
  return parse_table<FrameRecord>(text, kFramesCsv, kFramesCsvHeader, frames_row,
                                  [](const FrameRecord& r, const FrameRecord& prev) -> std::string {
                                    if (r.t_left_s < prev.t_left_s) return backwards("t_left_s", r.t_left_s, prev.t_left_s);
                                    if (r.t_right_s < prev.t_right_s)
                                      return backwards("t_right_s", r.t_right_s, prev.t_right_s);
                                    return "";
                                  });
}

namespace {
std::string check_force_row(const ForceSample& s, const ForceSample& prev) {
  if (s.time_s < prev.time_s) return backwards("time_s", s.time_s, prev.time_s);
  return "";
}
}  // namespace

Result<CsvTable<ForceSample>> parse_force_csv(const std::string& text) {
  return parse_table<ForceSample>(text, kForceCsv, kForceCsvHeader, force_row, check_force_row);
}

Result<CsvScan> scan_force_csv(std::istream& in,
                               const std::function<void(const ForceSample&, std::uint64_t, std::size_t)>& on_row) {
  return scan_table<ForceSample>(in, kForceCsv, kForceCsvHeader, force_row, check_force_row, on_row);
}

std::optional<ForceSample> nearest_force_sample(const std::vector<ForceSample>& samples, double t_s) {
  const ForceSample* best = nullptr;
  for (const auto& s : samples)
    if (!best || std::abs(s.time_s - t_s) < std::abs(best->time_s - t_s)) best = &s;
  if (!best) return std::nullopt;
  return *best;
}

std::string utc_now_iso8601() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace palpation::hal::session

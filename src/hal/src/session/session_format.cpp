#include <hal/session/session_format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <limits>

namespace palpation::hal::session {

std::string segment_file_name(SourceId eye, int segment) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%05d.mkv", eye == SourceId::Right ? "right" : "left", segment);
  return buf;
}

namespace {

// Member lookups that tolerate a missing key (older writers) but not a wrong type.
class Fields {
 public:
  explicit Fields(const json::Value& obj, std::string where) : obj_(obj), where_(std::move(where)) {}
  const std::string& error() const { return error_; }
  bool ok() const { return error_.empty(); }

  void number(const char* key, double& out) {
    const json::Value* v = obj_.find(key);
    if (!v || v->is_null()) return;
    if (!v->is_number()) return bad(key, "a number");
    out = v->as_double();
  }
  template <typename Int>
  void integer(const char* key, Int& out) {
    const json::Value* v = obj_.find(key);
    if (!v || v->is_null()) return;
    if (!v->is_integer()) return bad(key, "an integer");
    out = static_cast<Int>(v->as_int());
  }
  void string(const char* key, std::string& out) {
    const json::Value* v = obj_.find(key);
    if (!v || v->is_null()) return;
    if (!v->is_string()) return bad(key, "a string");
    out = v->as_string();
  }
  void boolean(const char* key, bool& out) {
    const json::Value* v = obj_.find(key);
    if (!v || v->is_null()) return;
    if (!v->is_bool()) return bad(key, "true or false");
    out = v->as_bool();
  }

 private:
  void bad(const char* key, const char* what) {
    if (error_.empty()) error_ = "session.json: " + where_ + key + " must be " + what;
  }
  const json::Value& obj_;
  std::string where_;
  std::string error_;
};

}  // namespace

json::Value to_json(const SessionMetadata& m) {
  json::Value j = json::Value::object();
  j["format_version"] = m.format_version;
  j["complete"] = m.complete;
  j["created_utc"] = m.created_utc;
  j["start_time_s"] = m.start_time_s;
  j["fps"] = m.fps;
  j["force_rate_hz"] = m.force_rate_hz;
  json::Value& dev = j["devices"];
  dev = json::Value::object();
  dev["left_camera"] = m.left_camera;
  dev["right_camera"] = m.right_camera;
  dev["force_sensor"] = m.force_sensor;
  json::Value& cal = j["calibration"];
  cal = json::Value::object();
  cal["file"] = m.calibration_file.empty() ? json::Value() : json::Value(m.calibration_file);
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
  json::Value& counts = j["counts"];
  counts = json::Value::object();
  counts["frames"] = static_cast<long long>(m.frames);
  counts["force_samples"] = static_cast<long long>(m.force_samples);
  counts["dropped_left"] = static_cast<long long>(m.dropped_left);
  counts["dropped_right"] = static_cast<long long>(m.dropped_right);
  if (m.scenario) {
    json::Value& s = j["scenario"];
    s = json::Value::object();
    s["name"] = m.scenario->name;
    s["tumor"] = m.scenario->tumor.empty() ? json::Value() : json::Value(m.scenario->tumor);
    s["seed"] = static_cast<unsigned long long>(m.scenario->seed);
    s["seconds"] = m.scenario->seconds;
    json::Value files = json::Value::array();
    for (const auto& f : m.scenario->truth_files) files.push_back(f);
    s["truth_files"] = files;
  }
  json::Value& ann = j["annotations"];
  ann = json::Value::object();
  json::Value templates = json::Value::array();
  for (const auto& t : m.templates) {
    json::Value o = json::Value::object();
    o["frame"] = static_cast<long long>(t.frame);
    o["eye"] = t.eye;
    o["x_px"] = t.x_px;
    o["y_px"] = t.y_px;
    o["width_px"] = t.width_px;
    o["height_px"] = t.height_px;
    o["label"] = t.label;
    templates.push_back(o);
  }
  ann["templates"] = templates;
  json::Value points = json::Value::array();
  for (const auto& p : m.palpated_points) {
    json::Value o = json::Value::object();
    o["frame"] = static_cast<long long>(p.frame);
    o["x_px"] = p.x_px;
    o["y_px"] = p.y_px;
    o["label"] = p.label;
    points.push_back(o);
  }
  ann["palpated_points"] = points;
  return j;
}

Result<SessionMetadata> metadata_from_json(const json::Value& j) {
  using R = Result<SessionMetadata>;
  if (!j.is_object()) return R::failure("session.json: not a JSON object");
  const json::Value* ver = j.find("format_version");
  if (!ver || !ver->is_integer()) return R::failure("session.json: missing integer format_version");
  if (ver->as_int() > kFormatVersion)
    return R::failure("session.json: format_version " + std::to_string(ver->as_int()) +
                      " is newer than this build supports (" + std::to_string(kFormatVersion) +
                      "); use a newer palpation");
  if (ver->as_int() < 1) return R::failure("session.json: invalid format_version " + std::to_string(ver->as_int()));

  SessionMetadata m;
  m.format_version = static_cast<int>(ver->as_int());
  Fields top(j, "");
  top.boolean("complete", m.complete);
  top.string("created_utc", m.created_utc);
  top.number("start_time_s", m.start_time_s);
  top.number("fps", m.fps);
  top.number("force_rate_hz", m.force_rate_hz);
  if (!top.ok()) return R::failure(top.error());
  if (!(m.fps > 0.0)) return R::failure("session.json: fps must be positive");

  if (const json::Value* d = j.find("devices"); d && d->is_object()) {
    Fields f(*d, "devices.");
    f.string("left_camera", m.left_camera);
    f.string("right_camera", m.right_camera);
    f.string("force_sensor", m.force_sensor);
    if (!f.ok()) return R::failure(f.error());
  }
  if (const json::Value* c = j.find("calibration"); c && c->is_object()) {
    Fields f(*c, "calibration.");
    f.string("file", m.calibration_file);
    if (!f.ok()) return R::failure(f.error());
  }
  const json::Value* v = j.find("video");
  if (!v || !v->is_object()) return R::failure("session.json: missing video object");
  {
    Fields f(*v, "video.");
    f.string("codec", m.video.codec);
    f.string("container", m.video.container);
    f.integer("width", m.video.width);
    f.integer("height", m.video.height);
    f.boolean("color", m.video.color);
    f.integer("frames_per_segment", m.video.frames_per_segment);
    if (!f.ok()) return R::failure(f.error());
    if (m.video.frames_per_segment < 1) return R::failure("session.json: video.frames_per_segment must be >= 1");
    if (m.video.width < 1 || m.video.height < 1) return R::failure("session.json: video.width/height must be positive");
  }
  if (const json::Value* c = j.find("counts"); c && c->is_object()) {
    Fields f(*c, "counts.");
    f.integer("frames", m.frames);
    f.integer("force_samples", m.force_samples);
    f.integer("dropped_left", m.dropped_left);
    f.integer("dropped_right", m.dropped_right);
    if (!f.ok()) return R::failure(f.error());
  }
  if (const json::Value* s = j.find("scenario"); s && s->is_object()) {
    ScenarioRecord rec;
    Fields f(*s, "scenario.");
    f.string("name", rec.name);
    f.string("tumor", rec.tumor);
    f.integer("seed", rec.seed);
    f.number("seconds", rec.seconds);
    if (!f.ok()) return R::failure(f.error());
    if (const json::Value* tf = s->find("truth_files"); tf && tf->is_array())
      for (const auto& e : tf->items())
        if (e.is_string()) rec.truth_files.push_back(e.as_string());
    m.scenario = rec;
  }
  if (const json::Value* a = j.find("annotations"); a && a->is_object()) {
    if (const json::Value* t = a->find("templates"); t && t->is_array()) {
      for (const auto& e : t->items()) {
        TemplateAnnotation ta;
        Fields f(e, "annotations.templates[].");
        f.integer("frame", ta.frame);
        f.string("eye", ta.eye);
        f.number("x_px", ta.x_px);
        f.number("y_px", ta.y_px);
        f.integer("width_px", ta.width_px);
        f.integer("height_px", ta.height_px);
        f.string("label", ta.label);
        if (!f.ok()) return R::failure(f.error());
        m.templates.push_back(ta);
      }
    }
    if (const json::Value* p = a->find("palpated_points"); p && p->is_array()) {
      for (const auto& e : p->items()) {
        PalpatedPointAnnotation pa;
        Fields f(e, "annotations.palpated_points[].");
        f.integer("frame", pa.frame);
        f.number("x_px", pa.x_px);
        f.number("y_px", pa.y_px);
        f.string("label", pa.label);
        if (!f.ok()) return R::failure(f.error());
        m.palpated_points.push_back(pa);
      }
    }
  }
  return m;
}

namespace {

std::string fmt(double d) {
  if (!std::isfinite(d)) return "";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", d);
  if (std::strtod(buf, nullptr) != d) std::snprintf(buf, sizeof buf, "%.17g", d);
  return buf;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    std::size_t comma = line.find(',', start);
    if (comma == std::string::npos) {
      std::string last = line.substr(start);
      if (!last.empty() && last.back() == '\r') last.pop_back();
      out.push_back(last);
      return out;
    }
    out.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return *end == '\0' && errno != ERANGE && std::isfinite(out);
}

bool parse_i64(const std::string& s, std::int64_t& out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  out = v;
  return *end == '\0' && errno != ERANGE;
}

bool parse_u64(const std::string& s, std::uint64_t& out) {
  if (s.empty() || s[0] == '-') return false;
  errno = 0;
  char* end = nullptr;
  unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  out = v;
  return *end == '\0' && errno != ERANGE;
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

Result<FrameRecord> parse_frames_csv_row(const std::string& line) {
  using R = Result<FrameRecord>;
  auto f = split_csv(line);
  if (f.size() != 4) return R::failure("frames.csv: expected 4 fields, got " + std::to_string(f.size()));
  FrameRecord r;
  if (!parse_i64(f[0], r.frame)) return R::failure("frames.csv: bad frame '" + f[0] + "'");
  if (!parse_double(f[1], r.t_left_s)) return R::failure("frames.csv: bad t_left_s '" + f[1] + "'");
  if (!parse_double(f[2], r.t_right_s)) return R::failure("frames.csv: bad t_right_s '" + f[2] + "'");
  if (!f[3].empty()) {
    std::uint64_t serial = 0;
    if (!parse_u64(f[3], serial)) return R::failure("frames.csv: bad force_serial '" + f[3] + "'");
    r.force_serial = serial;
  }
  return r;
}

Result<ForceSample> parse_force_csv_row(const std::string& line) {
  using R = Result<ForceSample>;
  auto f = split_csv(line);
  if (f.size() != 9) return R::failure("force.csv: expected 9 fields, got " + std::to_string(f.size()));
  ForceSample s;
  if (!parse_double(f[0], s.time_s)) return R::failure("force.csv: bad time_s '" + f[0] + "'");
  if (!parse_u64(f[1], s.serial)) return R::failure("force.csv: bad serial '" + f[1] + "'");
  static const char* wl_names[] = {"wl1_nm", "wl2_nm", "wl3_nm", "wl4_nm"};
  for (int i = 0; i < 4; ++i) {
    const std::string& field = f[static_cast<std::size_t>(2 + i)];
    double& wl = s.wavelength_nm[static_cast<std::size_t>(i)];
    if (field.empty()) wl = std::numeric_limits<double>::quiet_NaN();  // peak lost
    else if (!parse_double(field, wl)) return R::failure(std::string("force.csv: bad ") + wl_names[i] + " '" + field + "'");
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (f[6].empty() && f[7].empty() && f[8].empty()) {
    s.fx_n = s.fy_n = s.f_n = nan;
    s.force_valid = false;
    return s;
  }
  if (!parse_double(f[6], s.fx_n)) return R::failure("force.csv: bad fx_n '" + f[6] + "'");
  if (!parse_double(f[7], s.fy_n)) return R::failure("force.csv: bad fy_n '" + f[7] + "'");
  if (!parse_double(f[8], s.f_n)) return R::failure("force.csv: bad f_n '" + f[8] + "'");
  s.force_valid = true;
  return s;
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

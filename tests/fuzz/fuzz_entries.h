#pragma once
// The fuzz entry functions, shared by the libFuzzer targets (fuzz_session_json.cpp,
// fuzz_force_csv.cpp; clang, PALPATION_BUILD_FUZZ=ON) and by the corpus test that runs every
// file of tests/fuzz/corpus/ through them in the normal build
// (src/hal/tests/session_fuzz_corpus_test.cpp). Each feeds one input to the real parsing
// functions and checks what must hold for any input: no crash (the sanitizers watch), one-line
// errors naming the file, and what parses writes back and reparses to the same values.
// Returns "" or what went wrong.

#include <hal/session/json.h>
#include <hal/session/session_format.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace palpation::fuzz {

inline bool fuzz_one_line(const std::string& s) { return !s.empty() && s.find('\n') == std::string::npos; }

inline bool fuzz_starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// session.json: json::parse, dump/reparse, metadata_from_json, to_json/reparse.
inline std::string session_json_one_input(const std::uint8_t* data, std::size_t size) {
  namespace json = hal::json;
  namespace session = hal::session;
  const std::string text = size ? std::string(reinterpret_cast<const char*>(data), size) : std::string();
  auto doc = json::parse(text);
  if (!doc) {
    if (!fuzz_one_line(doc.error()) || !fuzz_starts_with(doc.error(), "JSON: "))
      return "json::parse error is not one 'JSON: ' line: " + doc.error();
    auto meta = session::parse_session_json(text);
    if (meta || !fuzz_starts_with(meta.error(), "session.json: JSON: "))
      return "parse_session_json disagrees with json::parse";
    return "";
  }
  for (int indent : {2, 0}) {
    const std::string dumped = json::dump(*doc, indent);
    auto again = json::parse(dumped);
    if (!again) return "dump(" + std::to_string(indent) + ") does not reparse: " + again.error();
    if (json::dump(*again, indent) != dumped) return "dump(" + std::to_string(indent) + ") changes on reparse";
  }
  auto meta = session::metadata_from_json(*doc);
  if (!meta) {
    if (!fuzz_one_line(meta.error()) || !fuzz_starts_with(meta.error(), "session.json: "))
      return "metadata_from_json error is not one 'session.json: ' line: " + meta.error();
    return "";
  }
  const json::Value written = session::to_json(*meta);
  const std::string text1 = json::dump(written, 2);
  auto meta2 = session::parse_session_json(text1);
  if (!meta2) return "to_json output is refused: " + meta2.error();
  if (json::dump(session::to_json(*meta2), 2) != text1) return "metadata changes when written and read back";
  // Every unknown top-level member is written back as it was.
  for (const auto& [key, value] : meta->unknown.top.items()) {
    const json::Value* out = json::find(written, key);
    const json::Value* in = json::find(*doc, key);
    if (!out || !in) return "unknown member '" + key + "' lost on re-save";
    if (json::dump(*out, 0) != json::dump(*in, 0) || json::dump(value, 0) != json::dump(*in, 0)) return "unknown member '" + key + "' changed";
  }
  return "";
}

inline bool fuzz_same_double(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::memcmp(&a, &b, sizeof a) == 0;  // bit-exact, -0.0 included
}

// force.csv (and frames.csv, which shares the row code): the whole-file parser on the input
// as a file, then each line as a row, written back and reparsed.
inline std::string force_csv_one_input(const std::uint8_t* data, std::size_t size) {
  namespace session = hal::session;
  const std::string text = size ? std::string(reinterpret_cast<const char*>(data), size) : std::string();
  for (const bool force : {true, false}) {
    const char* header = force ? session::kForceCsvHeader : session::kFramesCsvHeader;
    // As written (the header usually fails) and with the right header in front.
    for (const std::string& file : {text, std::string(header) + "\n" + text}) {
      if (force) {
        auto t = session::parse_force_csv(file);
        if (!t) {
          if (!fuzz_one_line(t.error()) || !fuzz_starts_with(t.error(), "force.csv")) return "bad error: " + t.error();
          continue;
        }
        if (t->dropped_tail > 1) return "more than one dropped tail line";
        for (std::size_t i = 1; i < t->rows.size(); ++i)
          if (t->rows[i].time_s < t->rows[i - 1].time_s) return "force.csv rows kept out of time order";
      } else {
        auto t = session::parse_frames_csv(file);
        if (!t) {
          if (!fuzz_one_line(t.error()) || !fuzz_starts_with(t.error(), "frames.csv")) return "bad error: " + t.error();
          continue;
        }
        if (t->dropped_tail > 1) return "more than one dropped tail line";
        for (std::size_t i = 1; i < t->rows.size(); ++i)
          if (t->rows[i].t_left_s < t->rows[i - 1].t_left_s || t->rows[i].t_right_s < t->rows[i - 1].t_right_s)
            return "frames.csv rows kept out of time order";
      }
    }
  }
  std::size_t pos = 0;
  while (pos <= text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (auto s = session::parse_force_csv_row(line)) {
      const std::string row = session::force_csv_row(*s);
      auto back = session::parse_force_csv_row(row);
      if (!back) return "force_csv_row output is refused: " + back.error();
      bool same = back->serial == s->serial && back->force_valid == s->force_valid &&
                  fuzz_same_double(back->time_s, s->time_s);
      for (std::size_t i = 0; i < 4; ++i) same = same && fuzz_same_double(back->wavelength_nm[i], s->wavelength_nm[i]);
      if (s->force_valid)
        same = same && fuzz_same_double(back->fx_n, s->fx_n) && fuzz_same_double(back->fy_n, s->fy_n) &&
               fuzz_same_double(back->f_n, s->f_n);
      if (!same) return "force row changes when written and read back: " + row;
      if (!std::isfinite(s->time_s)) return "non-finite time_s accepted";
    } else if (!fuzz_one_line(s.error()) || !fuzz_starts_with(s.error(), "force.csv: ")) {
      return "bad force row error: " + s.error();
    }
    if (auto f = session::parse_frames_csv_row(line)) {
      const std::string row = session::frames_csv_row(*f);
      auto back = session::parse_frames_csv_row(row);
      if (!back) return "frames_csv_row output is refused: " + back.error();
      if (back->frame != f->frame || back->force_serial != f->force_serial ||
          !fuzz_same_double(back->t_left_s, f->t_left_s) || !fuzz_same_double(back->t_right_s, f->t_right_s))
        return "frames row changes when written and read back: " + row;
    } else if (!fuzz_one_line(f.error()) || !fuzz_starts_with(f.error(), "frames.csv: ")) {
      return "bad frames row error: " + f.error();
    }
  }
  return "";
}

}  // namespace palpation::fuzz

// Versions and bad input (docs/session-format.md, "Bad input"): unknown session.json
// members survive a re-save, a newer format_version is refused, damaged files give one-line
// errors naming the file and line (or segment), the good part is used where that is safe,
// and numbers do not depend on the process locale.
#include "session_test_util.h"

#include <hal/session/json.h>
#include <hal/session/session_format.h>
#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <clocale>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace fs = std::filesystem;
using namespace palpation;
using namespace palpation::hal;
using namespace palpation::hal::session;
using namespace palpation::hal::session::testing;

namespace {

void spit(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary | std::ios::trunc) << text; }

bool one_line(const std::string& s) { return !s.empty() && s.find('\n') == std::string::npos; }

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

std::string all_warnings(const SessionReader& r) {
  std::string out;
  for (const auto& w : r.warnings()) out += w + "\n";
  return out;
}

// 25 pairs in segments of 10 (00000, 00001 full, 00002 with 5), 3 force samples per pair.
void make_session(const std::string& dir, int pairs = 25, SessionWriterOptions opt = small_options()) {
  auto w = SessionWriter::create(dir, opt);
  ASSERT_TRUE(w.ok()) << w.error();
  std::uint64_t serial = 0;
  for (int k = 0; k < pairs; ++k) {
    std::vector<ForceSample> chunk;
    for (int j = 0; j < 3; ++j) chunk.push_back(synthetic_force(serial++, 90.0));
    StereoPair p = synthetic_pair(k);
    p.force = chunk.back();
    ASSERT_TRUE((*w)->write_force(chunk).ok());
    ASSERT_TRUE((*w)->write_pair(p).ok());
  }
  (*w)->add_template({3, "left", 40.5, 30.25, 20, 20, "tool tip"});
  (*w)->add_palpated_point({12, 50.0, 33.0, "p0"});
  ASSERT_TRUE((*w)->close().ok());
}

void expect_pixels(const std::shared_ptr<const SessionReader>& r, std::int64_t count) {
  for (SourceId eye : {SourceId::Left, SourceId::Right}) {
    SessionVideoReader video(r, eye);
    for (std::int64_t k = 0; k < count; ++k) {
      auto img = video.read(k);
      ASSERT_TRUE(img.ok()) << img.error();
      EXPECT_EQ(cv::norm(*img, synthetic_image(static_cast<int>(k), eye), cv::NORM_INF), 0.0)
          << to_string(eye) << " frame " << k;
    }
  }
}

// Replaces line `line_no` (1-based, header = 1) of a CSV file.
void replace_line(const fs::path& p, int line_no, const std::string& with) {
  std::istringstream in(slurp(p));
  std::string out, line;
  for (int n = 1; std::getline(in, line); ++n) out += (n == line_no ? with : line) + "\n";
  spit(p, out);
}


// A session.json with a member this build does not know in every object it reads.
const char* kJsonWithUnknown = R"({
  "format_version": 1,
  "complete": true,
  "created_utc": "2026-12-12T17:58:29Z",
  "start_time_s": 0.5,
  "fps": 30.0,
  "force_rate_hz": 1000.0,
  "devices": {"left_camera": "sim:left", "right_camera": "sim:right", "force_sensor": "sim", "serial_numbers": ["A1", "B2"]},
  "calibration": {"file": "calibration.yaml", "checksum": "sha256:00ff"},
  "video": {"codec": "FFV1", "container": "matroska", "width": 96, "height": 64, "color": true, "frames_per_segment": 10,
            "left_pattern": "left_%05d.mkv", "right_pattern": "right_%05d.mkv", "bit_depth": 8, "hdr": {"gamma": 2.2}},
  "counts": {"frames": 25, "force_samples": 75, "dropped_left": 0, "dropped_right": 1, "late_pairs": 4},
  "scenario": {"name": "phantom", "tumor": "oval", "seed": 7, "seconds": 3.0, "truth_files": ["truth_tool.csv"],
               "renderer": "v2"},
  "annotations": {
    "templates": [{"frame": 3, "eye": "left", "x_px": 40.5, "y_px": 30.25, "width_px": 20, "height_px": 20,
                   "label": "tool tip", "confidence": 0.75},
                  {"frame": 9, "eye": "right", "x_px": 1.0, "y_px": 2.0, "width_px": 8, "height_px": 8, "label": "b"}],
    "palpated_points": [{"frame": 12, "x_px": 50.0, "y_px": 33.0, "label": "p0", "force_n": 1.5, "by": null}],
    "regions": [{"polygon": [[1, 2], [3, 4]]}]
  },
  "operator": {"name": "Dr. X", "notes": "caf\u00e9 \"quoted\""},
  "big_serial": 18446744073709551,
  "empty_object": {},
  "flag": false
})";

}  // namespace

// ---- 1. unknown keys survive reading and writing back ----

TEST(SessionUnknownKeys, MetadataToJsonWritesBackEveryUnknownMember) {
  auto doc = json::parse(kJsonWithUnknown);
  ASSERT_TRUE(doc.ok()) << doc.error();
  auto meta = metadata_from_json(*doc);
  ASSERT_TRUE(meta.ok()) << meta.error();
  EXPECT_FALSE(meta->unknown.empty());
  EXPECT_EQ(meta->unknown.top.find("operator")->find("name")->get<std::string>(), "Dr. X");
  EXPECT_EQ(meta->unknown.devices.size(), 1u);
  EXPECT_EQ(meta->unknown.video.find("bit_depth")->get<long long>(), 8);
  ASSERT_EQ(meta->unknown.templates.size(), 2u);
  EXPECT_DOUBLE_EQ(meta->unknown.templates[0].find("confidence")->get<double>(), 0.75);
  EXPECT_TRUE(meta->unknown.templates[1].is_null());  // no unknown members in that entry
  // Known keys come out in the writer's order, unknown ones after them in file order: the
  // example is written in that order, so the re-save is the same document.
  EXPECT_EQ(to_json(*meta).dump(2), doc->dump(2));
  // Known values are still read.
  EXPECT_EQ(meta->dropped_right, 1);
  EXPECT_EQ(meta->scenario->seed, 7u);
  ASSERT_EQ(meta->palpated_points.size(), 1u);
  EXPECT_EQ(meta->palpated_points[0].label, "p0");
}

TEST(SessionUnknownKeys, KnownKeyWinsAndAddedAnnotationsHaveNoExtras) {
  auto meta = parse_session_json(kJsonWithUnknown);
  ASSERT_TRUE(meta.ok()) << meta.error();
  meta->unknown.top["fps"] = 99.0;  // a known key: the metadata value is written
  meta->templates.push_back({20, "left", 5.0, 6.0, 10, 10, "new"});
  meta->fps = 25.0;
  json::Value j = to_json(*meta);
  EXPECT_DOUBLE_EQ(j.find("fps")->get<double>(), 25.0);
  const auto& t = j.at("annotations").at("templates");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_TRUE(t[0].contains("confidence"));
  EXPECT_FALSE(t[2].contains("confidence"));
  EXPECT_EQ(t[2].find("label")->get<std::string>(), "new");
}

TEST(SessionUnknownKeys, SurviveReaderAndRewriteOfTheSessionFolder) {
  const std::string dir = scratch_dir("unknown");
  make_session(dir);
  const fs::path json_path = fs::path(dir) / kSessionJson;
  auto doc = json::parse(slurp(json_path));
  ASSERT_TRUE(doc.ok());
  (*doc)["operator"]["name"] = "Dr. X";
  (*doc)["video"]["bit_depth"] = 8;
  (*doc)["devices"]["serial_numbers"] = "A1";
  json::Value& ann = (*doc)["annotations"];
  json::Value rebuilt = json::Value::object();
  for (const auto& [k, v] : ann.items()) {
    if (k != "templates") { rebuilt[k] = v; continue; }
    json::Value list = json::Value::array();
    for (const auto& e : v) {
      json::Value entry = e;
      entry["confidence"] = 0.75;
      list.push_back(entry);
    }
    rebuilt[k] = list;
  }
  ann = rebuilt;
  spit(json_path, doc->dump(2));

  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_FALSE((*r)->truncated()) << all_warnings(**r);
  SessionMetadata meta = (*r)->metadata();
  meta.palpated_points.push_back({20, 1.0, 2.0, "added"});
  ASSERT_TRUE(write_session_metadata(dir, meta).ok());

  auto back = json::parse(slurp(json_path));
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->find("operator")->find("name")->get<std::string>(), "Dr. X");
  EXPECT_EQ(back->find("video")->find("bit_depth")->get<long long>(), 8);
  EXPECT_EQ(back->find("devices")->find("serial_numbers")->get<std::string>(), "A1");
  EXPECT_DOUBLE_EQ(back->find("annotations")->find("templates")->at(0).find("confidence")->get<double>(), 0.75);
  EXPECT_EQ(back->find("annotations")->find("palpated_points")->size(), 2u);
  auto again = SessionReader::open(dir);
  ASSERT_TRUE(again.ok()) << again.error();
  EXPECT_FALSE((*again)->truncated()) << all_warnings(**again);

  // A new session written with that metadata (e.g. an export) keeps them too.
  const std::string copy = scratch_dir("unknown_copy");
  SessionWriterOptions opt = small_options();
  opt.metadata = meta;
  {
    auto w = SessionWriter::create(copy, opt);
    ASSERT_TRUE(w.ok()) << w.error();
    ASSERT_TRUE((*w)->close().ok());
  }
  auto copied = json::parse(slurp(fs::path(copy) / kSessionJson));
  ASSERT_TRUE(copied.ok());
  EXPECT_EQ(copied->find("operator")->find("name")->get<std::string>(), "Dr. X");
  EXPECT_FALSE(write_session_metadata(dir + "/no/such/folder", meta).ok());
  fs::remove_all(dir);
  fs::remove_all(copy);
}

// ---- 2. versions ----

TEST(SessionVersion, NewerFormatVersionRefusedWithTheDocumentedMessage) {
  auto doc = json::parse(kJsonWithUnknown);
  ASSERT_TRUE(doc.ok());
  (*doc)["format_version"] = 2;
  auto m = metadata_from_json(*doc);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error(), "session.json: format_version 2 is newer than this build supports (1); use a newer palpation");
  (*doc)["format_version"] = 0;
  EXPECT_FALSE(metadata_from_json(*doc).ok());
  (*doc)["format_version"] = "1";
  EXPECT_FALSE(metadata_from_json(*doc).ok());
}

TEST(SessionVersion, WrongTypesAndRangesAreOneLineErrors) {
  auto with = [](const char* key_path_json) {
    std::string text = kJsonWithUnknown;
    return parse_session_json(text.replace(text.find("\"flag\": false"), 13, key_path_json));
  };
  auto bad_width = parse_session_json(std::string(kJsonWithUnknown).replace(
      std::string(kJsonWithUnknown).find("\"width\": 96"), 11, "\"width\": 4294967392"));
  ASSERT_FALSE(bad_width.ok());
  EXPECT_TRUE(contains(bad_width.error(), "video.width must be an integer in")) << bad_width.error();
  auto neg_seed = parse_session_json(std::string(kJsonWithUnknown).replace(
      std::string(kJsonWithUnknown).find("\"seed\": 7"), 9, "\"seed\": -7"));
  ASSERT_FALSE(neg_seed.ok());
  EXPECT_TRUE(contains(neg_seed.error(), "scenario.seed")) << neg_seed.error();
  auto syntax = with("\"flag\": fals");
  ASSERT_FALSE(syntax.ok());
  const std::string text = kJsonWithUnknown;
  const auto flag_line = 1 + std::count(text.begin(), text.begin() + static_cast<long>(text.find("\"flag\"")), '\n');
  // (nlohmann-json stops at the byte after the bad literal: the line is exact, the column is
  // where reading stopped.)
  EXPECT_TRUE(contains(syntax.error(), "session.json: JSON: invalid literal at line " + std::to_string(flag_line) +
                                           ", column ")) << syntax.error();
  EXPECT_TRUE(one_line(syntax.error()));
  auto entry = parse_session_json(R"({"format_version": 1, "video": {"width": 2, "height": 2},
                                      "annotations": {"templates": [5]}})");
  ASSERT_FALSE(entry.ok());
  EXPECT_TRUE(contains(entry.error(), "annotations.templates[] entries must be objects")) << entry.error();
}

TEST(SessionJson, StrictNumbersAndSurrogates) {
  EXPECT_FALSE(json::parse("[01]").ok());
  EXPECT_FALSE(json::parse("[-01.5]").ok());
  EXPECT_TRUE(json::parse("[0, -0, 0.5, 10]").ok());
  auto huge = json::parse("[1e400]");
  ASSERT_FALSE(huge.ok());
  EXPECT_TRUE(contains(huge.error(), "out of range")) << huge.error();
  auto tiny = json::parse("[1e-400, -2.5e-999]");
  ASSERT_TRUE(tiny.ok()) << tiny.error();
  EXPECT_EQ(tiny->at(0).get<double>(), 0.0);
  EXPECT_TRUE(std::signbit(tiny->at(1).get<double>()));
  auto big = json::parse("[123456789012345678901234567890]");  // beyond 64 bits: a double
  ASSERT_TRUE(big.ok());
  EXPECT_FALSE(big->at(0).is_number_integer());
  EXPECT_DOUBLE_EQ(big->at(0).get<double>(), 1.2345678901234568e29);
  auto pair = json::parse(R"(["\ud83d\ude00"])");
  ASSERT_TRUE(pair.ok()) << pair.error();
  EXPECT_EQ(pair->at(0).get<std::string>(), "\xF0\x9F\x98\x80");
  // A lone surrogate is not a character: refused (it has no valid UTF-8 form).
  auto lone = json::parse(R"(["\ud800\u0041"])");
  ASSERT_FALSE(lone.ok());
  EXPECT_TRUE(contains(lone.error(), "surrogate")) << lone.error();
  auto where = json::parse("{\n  \"a\": 1,\n  \"b\": ?\n}");
  ASSERT_FALSE(where.ok());
  EXPECT_TRUE(contains(where.error(), "line 3, column 8")) << where.error();
}

// ---- 3. bad input ----

TEST(SessionBadInput, MissingFramesCsvIsAnError) {
  const std::string dir = scratch_dir("noframes");
  make_session(dir);
  fs::remove(fs::path(dir) / kFramesCsv);
  auto r = SessionReader::open(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.error(), "frames.csv: missing")) << r.error();
  EXPECT_TRUE(one_line(r.error()));
  fs::remove_all(dir);
}

TEST(SessionBadInput, MissingForceCsvReadsTheVideoWithoutForce) {
  const std::string dir = scratch_dir("noforce");
  make_session(dir);
  fs::remove(fs::path(dir) / kForceCsv);
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->frames().size(), 25u);
  EXPECT_EQ((*r)->force_count(), 0);
  EXPECT_TRUE((*r)->truncated());
  EXPECT_TRUE(contains(all_warnings(**r), "force.csv: missing")) << all_warnings(**r);
  fs::remove_all(dir);
}

TEST(SessionBadInput, MissingMiddleSegmentKeepsThePairsBeforeIt) {
  const std::string dir = scratch_dir("gap");
  make_session(dir);
  fs::remove(fs::path(dir) / "left_00001.mkv");
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->frames().size(), 10u);
  EXPECT_EQ((*r)->force_count(), 75);  // force is independent of the video
  EXPECT_TRUE((*r)->truncated());
  const std::string w = all_warnings(**r);
  EXPECT_TRUE(contains(w, "left_00001.mkv: missing")) << w;
  EXPECT_TRUE(contains(w, "replaying the first 10 of 25 pairs")) << w;
  expect_pixels(*r, 10);
  fs::remove_all(dir);
}

TEST(SessionBadInput, MissingLastSegmentOfACompleteSessionIsNamed) {
  const std::string dir = scratch_dir("nolast");
  make_session(dir);
  fs::remove(fs::path(dir) / "right_00002.mkv");
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->frames().size(), 20u);
  EXPECT_TRUE(contains(all_warnings(**r), "right_00002.mkv: missing")) << all_warnings(**r);
  fs::remove_all(dir);
}

TEST(SessionBadInput, TruncatedMiddleSegmentKeepsItsDecodableFrames) {
  const std::string dir = scratch_dir("cut");
  make_session(dir);
  const fs::path seg = fs::path(dir) / "left_00001.mkv";
  fs::resize_file(seg, fs::file_size(seg) / 2);
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  const std::size_t n = (*r)->frames().size();
  EXPECT_GE(n, 10u);
  EXPECT_LT(n, 20u);
  EXPECT_TRUE((*r)->truncated());
  const std::string w = all_warnings(**r);
  EXPECT_TRUE(contains(w, "left_00001.mkv: damaged, truncated (")) << w;
  expect_pixels(*r, static_cast<std::int64_t>(n));  // what is kept is exact
  fs::remove_all(dir);
}

TEST(SessionBadInput, GarbageSegmentInTheMiddleKeepsThePairsBeforeIt) {
  const std::string dir = scratch_dir("garbage_mid");
  make_session(dir);
  const fs::path seg = fs::path(dir) / "right_00001.mkv";
  std::string junk(static_cast<std::size_t>(fs::file_size(seg)), '\0');
  std::mt19937 rng(5);
  for (char& c : junk) c = static_cast<char>(rng() & 0xFF);
  spit(seg, junk);
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->frames().size(), 10u);
  const std::string w = all_warnings(**r);
  EXPECT_TRUE(contains(w, "right_00001.mkv: damaged, not a Matroska file")) << w;
  expect_pixels(*r, 10);
  fs::remove_all(dir);
}

TEST(SessionBadInput, DamagedFirstSegmentLeavesNothingAndIsAnError) {
  const std::string dir = scratch_dir("garbage_first");
  make_session(dir);
  spit(fs::path(dir) / "left_00000.mkv", "this is not a video\n");
  auto r = SessionReader::open(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), "left_00000.mkv: damaged, not a Matroska file, 0 of its frames decodable; no stereo pair is replayable");
  fs::remove(fs::path(dir) / "left_00000.mkv");  // a gap at the start: also nothing
  auto r2 = SessionReader::open(dir);
  ASSERT_FALSE(r2.ok());
  EXPECT_TRUE(contains(r2.error(), "left_00000.mkv: missing")) << r2.error();
  fs::remove_all(dir);
}

struct BadRow {
  const char* file;
  int line;             // 1 = header
  const char* row;      // replaces that line
  const char* message;  // expected in the error
};

class SessionBadRows : public ::testing::TestWithParam<BadRow> {};

TEST_P(SessionBadRows, ErrorNamesFileAndLine) {
  const std::string dir = scratch_dir("row");
  make_session(dir, 12);
  const BadRow& c = GetParam();
  replace_line(fs::path(dir) / c.file, c.line, c.row);
  auto r = SessionReader::open(dir);
  ASSERT_FALSE(r.ok()) << c.row;
  EXPECT_TRUE(contains(r.error(), std::string(c.file) + " line " + std::to_string(c.line) + ": ")) << r.error();
  EXPECT_TRUE(contains(r.error(), c.message)) << r.error();
  EXPECT_TRUE(one_line(r.error())) << r.error();
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(
    Rows, SessionBadRows,
    ::testing::Values(
        BadRow{"force.csv", 6, "0.05,5,1535,1540,1545,1550,abc,0.1,0.2", "bad fx_n 'abc'"},
        BadRow{"force.csv", 6, "0.05,5,1535", "expected 9 fields, got 3"},
        BadRow{"force.csv", 6, "0.05,5,1535,1540,1545,1550,0.1,0.2,0.3,9", "expected 9 fields, got 10"},
        BadRow{"force.csv", 6, "nan,5,1535,1540,1545,1550,,,", "bad time_s 'nan'"},
        BadRow{"force.csv", 6, "0.05,5,inf,1540,1545,1550,,,", "bad wl1_nm 'inf'"},
        BadRow{"force.csv", 6, "0.05,5,1535,1540,1545,1550,0.1,-inf,0.3", "bad fy_n '-inf'"},
        BadRow{"force.csv", 6, "0.05,5,1535,1540,1545,1550,0.1,,0.3", "bad fy_n ''"},
        BadRow{"force.csv", 6, "0,05,5,1535,1540,1545,1550,,,", "expected 9 fields, got 10"},
        BadRow{"force.csv", 6, " 0.05,5,1535,1540,1545,1550,,,", "bad time_s ' 0.05'"},
        BadRow{"force.csv", 6, "0.05,-5,1535,1540,1545,1550,,,", "bad serial '-5'"},
        BadRow{"force.csv", 6, "0.0001,4,1535,1540,1545,1550,,,", "time_s 0.0001 goes backwards (previous row 0.0333333333333333"},
        BadRow{"force.csv", 1, "time,serial", "header is 'time,serial'"},
        BadRow{"frames.csv", 5, "3,0.01,0.2,", "t_left_s 0.01 goes backwards"},
        BadRow{"frames.csv", 5, "3,0.2,0.01,", "t_right_s 0.01 goes backwards"},
        BadRow{"frames.csv", 5, "3,0.1,0.1,x", "bad force_serial 'x'"},
        BadRow{"frames.csv", 5, "3,0.1,\x01\x02", "expected 4 fields, got 3"},
        BadRow{"frames.csv", 5, "3,0.1,0.1,1,2", "expected 4 fields, got 5"}));

TEST(SessionBadInput, BadRowQuotedShortAndPrintable) {
  auto r = parse_force_csv_row(std::string("0.1,") + std::string(200, 'x') + "\x01,1,2,3,4,,,");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), "force.csv: bad serial 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...'");
}

TEST(SessionBadInput, PartialLastLineIsStillIgnoredEvenWhenItGoesBackwards) {
  const std::string header = std::string(kForceCsvHeader) + "\n";
  auto t = parse_force_csv(header + "0.5,1,1,2,3,4,,,\n0.6,2,1,2,3,4,,,\n0.1,3,1,2,3");
  ASSERT_TRUE(t.ok()) << t.error();
  EXPECT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->dropped_tail, 1);
  auto complete_backwards = parse_force_csv(header + "0.5,1,1,2,3,4,,,\n0.6,2,1,2,3,4,,,\n0.1,3,1,2,3,4,,,\n");
  ASSERT_FALSE(complete_backwards.ok());
  EXPECT_EQ(complete_backwards.error(), "force.csv line 4: time_s 0.1 goes backwards (previous row 0.6)");
  auto equal_times = parse_frames_csv(std::string(kFramesCsvHeader) + "\n0,0.5,0.5,\n1,0.5,0.5,\n");
  ASSERT_TRUE(equal_times.ok()) << equal_times.error();
  auto empty = parse_force_csv("");
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.error(), "force.csv: empty file (no header)");
}

// ---- numbers independent of the process locale ----

TEST(SessionLocale, GermanNumericLocaleReadsAndWritesIdentically) {
  const std::string dir_c = scratch_dir("c");
  const std::string dir_de = scratch_dir("de");
  SessionWriterOptions opt = small_options();
  opt.metadata.created_utc = "2026-12-12T17:58:29Z";
  opt.metadata.start_time_s = 0.25;
  make_session(dir_c, 4, opt);

  const std::string old = std::setlocale(LC_NUMERIC, nullptr);
  const char* de = nullptr;
  for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "de_DE"})
    if ((de = std::setlocale(LC_NUMERIC, name))) break;
  if (!de) {
    std::setlocale(LC_NUMERIC, old.c_str());
    fs::remove_all(dir_c);
    GTEST_SKIP() << "no German locale installed (de_DE.UTF-8)";
  }
  char probe[16];
  std::snprintf(probe, sizeof probe, "%.1f", 0.5);
  const bool comma = std::string(probe) == "0,5";
  make_session(dir_de, 4, opt);
  auto r = SessionReader::open(dir_c);
  auto meta = parse_session_json(R"({"format_version": 1, "fps": 29.97, "video": {"width": 2, "height": 2}})");
  auto row = parse_force_csv_row("0.001,1,1534.99,1539.99,,1549.99,0.008,0.032,0.033");
  std::setlocale(LC_NUMERIC, old.c_str());

  EXPECT_TRUE(comma) << "the locale is active (printf gives " << probe << ")";
  for (const char* f : {kSessionJson, kFramesCsv, kForceCsv})
    EXPECT_EQ(slurp(fs::path(dir_de) / f), slurp(fs::path(dir_c) / f)) << f;
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_DOUBLE_EQ((*r)->metadata().start_time_s, 0.25);
  EXPECT_DOUBLE_EQ((*r)->frames()[1].t_left_s, 1.0 / 30.0);
  EXPECT_DOUBLE_EQ((*r)->load_force().value()[1].time_s, 1.0 / 90.0);
  ASSERT_TRUE(meta.ok()) << meta.error();
  EXPECT_DOUBLE_EQ(meta->fps, 29.97);
  ASSERT_TRUE(row.ok()) << row.error();
  EXPECT_DOUBLE_EQ(row->wavelength_nm[0], 1534.99);
  EXPECT_DOUBLE_EQ(row->f_n, 0.033);
  fs::remove_all(dir_c);
  fs::remove_all(dir_de);
}

// Session files written and read back: video pixel-exact, CSV values, JSON fields.
#include "session_test_util.h"

#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using namespace palpation;
using namespace palpation::hal;
using namespace palpation::hal::session;
using namespace palpation::hal::session::testing;

namespace {

double max_abs_diff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

}  // namespace

TEST(SessionJson, ParsesAndDumpsRoundTrip) {
  auto v = json::parse(R"({"a": 1, "b": [true, false, null, 2.5, -3e2], "c": {"s": "x\"y\u00e9"}, "big": 18446744073709551})");
  ASSERT_TRUE(v.ok()) << v.error();
  EXPECT_EQ(v->find("a")->get<long long>(), 1);
  EXPECT_TRUE(v->find("b")->at(0).get<bool>());
  EXPECT_TRUE(v->find("b")->at(2).is_null());
  EXPECT_DOUBLE_EQ(v->find("b")->at(4).get<double>(), -300.0);
  EXPECT_EQ(v->find("c")->find("s")->get<std::string>(), "x\"y\xc3\xa9");
  EXPECT_EQ(v->find("big")->get<long long>(), 18446744073709551LL);
  auto again = json::parse(v->dump(2));
  ASSERT_TRUE(again.ok()) << again.error();
  EXPECT_EQ(again->dump(0), v->dump(0));
  EXPECT_DOUBLE_EQ(json::parse(json::Value(0.1 + 0.2).dump(0))->get<double>(), 0.1 + 0.2);
}

TEST(SessionJson, RejectsMalformed) {
  EXPECT_FALSE(json::parse("{\"a\": }").ok());
  EXPECT_FALSE(json::parse("{\"a\": 1,}").ok());
  EXPECT_FALSE(json::parse("[1 2]").ok());
  EXPECT_FALSE(json::parse("{} x").ok());
  EXPECT_FALSE(json::parse("\"abc").ok());
  EXPECT_FALSE(json::parse("").ok());
}

TEST(SessionCsv, RowsRoundTripAndInvalidForceIsEmpty) {
  ForceSample s = synthetic_force(13);  // serial % 10 == 3: invalid
  ASSERT_FALSE(s.force_valid);
  std::string row = force_csv_row(s);
  EXPECT_EQ(row.substr(row.size() - 3), ",,,") << row;
  auto back = parse_force_csv_row(row);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_FALSE(back->force_valid);
  EXPECT_TRUE(std::isnan(back->f_n));
  EXPECT_EQ(back->serial, 13u);
  EXPECT_EQ(back->wavelength_nm, s.wavelength_nm);

  FrameRecord r{42, 1.4, 1.4004, std::nullopt};
  EXPECT_EQ(frames_csv_row(r), "42,1.4,1.4004,");
  auto fr = parse_frames_csv_row("42,1.4,1.4004,");
  ASSERT_TRUE(fr.ok());
  EXPECT_FALSE(fr->force_serial.has_value());
  EXPECT_FALSE(parse_frames_csv_row("42,abc,1.4,").ok());
  EXPECT_FALSE(parse_force_csv_row("1,2,3").ok());
}

TEST(SessionCsv, NearestForceSample) {
  std::vector<ForceSample> v;
  for (std::uint64_t i = 0; i < 10; ++i) v.push_back(synthetic_force(i, 100.0));
  EXPECT_EQ(nearest_force_sample(v, 0.034)->serial, 3u);
  EXPECT_EQ(nearest_force_sample(v, 0.036)->serial, 4u);
  EXPECT_EQ(nearest_force_sample(v, 5.0)->serial, 9u);
  EXPECT_FALSE(nearest_force_sample({}, 1.0).has_value());
}

TEST(SessionRoundTrip, VideoPixelExactCsvAndJson) {
  const std::string dir = scratch_dir("rt");
  const int frames = 25;  // 3 segments of 10: crosses segment boundaries
  std::vector<ForceSample> all_force;
  {
    auto w = SessionWriter::create(dir, small_options());
    ASSERT_TRUE(w.ok()) << w.error();
    std::uint64_t serial = 0;
    for (int k = 0; k < frames; ++k) {
      std::vector<ForceSample> chunk;
      for (int j = 0; j < 33; ++j) chunk.push_back(synthetic_force(serial++));
      StereoPair p = synthetic_pair(k);
      p.force = nearest_force_sample(chunk, p.time_s());
      ASSERT_TRUE((*w)->write_force(chunk).ok());
      ASSERT_TRUE((*w)->write_pair(p).ok());
      all_force.insert(all_force.end(), chunk.begin(), chunk.end());
    }
    (*w)->add_template({3, "left", 40.5, 30.25, 20, 20, "tool tip"});
    (*w)->add_palpated_point({12, 50.0, 33.0, "p0"});
    ASSERT_TRUE((*w)->close().ok());
  }
  EXPECT_TRUE(fs::exists(fs::path(dir) / "left_00002.mkv"));
  EXPECT_FALSE(fs::exists(fs::path(dir) / "left_00003.mkv"));
  EXPECT_FALSE(fs::exists(fs::path(dir) / "session.json.tmp"));

  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  const SessionReader& s = **r;
  EXPECT_FALSE(s.truncated());
  EXPECT_TRUE(s.warnings().empty()) << s.warnings().front();
  ASSERT_EQ(s.frames().size(), static_cast<std::size_t>(frames));
  const std::vector<ForceSample> force = s.load_force().value();
  ASSERT_EQ(force.size(), all_force.size());
  EXPECT_EQ(s.force_count(), static_cast<std::int64_t>(all_force.size()));

  // CSV values.
  for (int k = 0; k < frames; ++k) {
    const FrameRecord& fr = s.frames()[static_cast<std::size_t>(k)];
    EXPECT_EQ(fr.frame, k);
    EXPECT_DOUBLE_EQ(fr.t_left_s, k / 30.0);
    EXPECT_DOUBLE_EQ(fr.t_right_s, k / 30.0 + 0.0004);
    ASSERT_TRUE(fr.force_serial.has_value());
    // nearest sample to the pair time at 1 kHz: serial = round(t * 1000)
    EXPECT_EQ(*fr.force_serial, static_cast<std::uint64_t>(std::llround((k / 30.0 + 0.0002) * 1000.0)));
  }
  for (std::size_t i = 0; i < all_force.size(); ++i) {
    const ForceSample& a = all_force[i];
    const ForceSample& b = force[i];
    EXPECT_EQ(a.serial, b.serial);
    EXPECT_DOUBLE_EQ(a.time_s, b.time_s);
    EXPECT_EQ(a.wavelength_nm, b.wavelength_nm);
    EXPECT_EQ(a.force_valid, b.force_valid);
    if (a.force_valid) {
      EXPECT_DOUBLE_EQ(a.fx_n, b.fx_n);
      EXPECT_DOUBLE_EQ(a.f_n, b.f_n);
    } else {
      EXPECT_TRUE(std::isnan(b.f_n));
    }
  }

  // JSON fields.
  const SessionMetadata& m = s.metadata();
  EXPECT_EQ(m.format_version, kFormatVersion);
  EXPECT_TRUE(m.complete);
  EXPECT_EQ(m.left_camera, "test:left");
  EXPECT_EQ(m.force_sensor, "test");
  EXPECT_DOUBLE_EQ(m.fps, 30.0);
  EXPECT_EQ(m.frames, frames);
  EXPECT_EQ(m.video.frames_per_segment, 10);
  ASSERT_EQ(m.templates.size(), 1u);
  EXPECT_DOUBLE_EQ(m.templates[0].y_px, 30.25);
  EXPECT_EQ(m.templates[0].label, "tool tip");
  ASSERT_EQ(m.palpated_points.size(), 1u);
  EXPECT_EQ(m.palpated_points[0].frame, 12);
  EXPECT_EQ(slurp(s.calibration_path()), small_options().calibration_yaml);
  auto raw = json::parse(slurp(fs::path(dir) / "session.json"));
  ASSERT_TRUE(raw.ok());
  EXPECT_TRUE(raw->find("format_version")->is_number_integer());
  EXPECT_TRUE(raw->find("complete")->get<bool>());

  // Video, pixel-exact, sequential and by random access (seek backwards, across segments).
  for (SourceId eye : {SourceId::Left, SourceId::Right}) {
    SessionVideoReader video(*r, eye);
    for (int k = 0; k < frames; ++k) {
      auto img = video.read(k);
      ASSERT_TRUE(img.ok()) << img.error();
      ASSERT_EQ(img->type(), CV_8UC3);
      EXPECT_EQ(max_abs_diff(*img, synthetic_image(k, eye)), 0.0) << to_string(eye) << " frame " << k;
    }
    for (int k : {17, 4, 20, 21, 9, 0, 24}) {
      auto img = video.read(k);
      ASSERT_TRUE(img.ok()) << img.error();
      EXPECT_EQ(max_abs_diff(*img, synthetic_image(k, eye)), 0.0) << "seek to " << k;
    }
    EXPECT_FALSE(video.read(frames).ok());
    EXPECT_FALSE(video.read(-1).ok());
  }

  auto sum = s.summary();
  EXPECT_EQ(sum.frames, frames);
  EXPECT_NEAR(sum.duration_s, frames / 30.0, 1e-9);  // last - first pair time + one period
  EXPECT_EQ(sum.force_samples, static_cast<std::int64_t>(all_force.size()));
  EXPECT_NEAR(sum.measured_force_rate_hz, 1000.0, 1e-6);
  fs::remove_all(dir);
}

TEST(SessionRoundTrip, GreyVideoPixelExact) {
  const std::string dir = scratch_dir("grey");
  auto opt = small_options();
  opt.metadata.video.color = false;
  {
    auto w = SessionWriter::create(dir, opt);
    ASSERT_TRUE(w.ok()) << w.error();
    for (int k = 0; k < 5; ++k) ASSERT_TRUE((*w)->write_pair(synthetic_pair(k, 30.0, 96, 64, false)).ok());
    ASSERT_TRUE((*w)->close().ok());
  }
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  SessionVideoReader video(*r, SourceId::Right);
  for (int k = 0; k < 5; ++k) {
    auto img = video.read(k);
    ASSERT_TRUE(img.ok()) << img.error();
    ASSERT_EQ(img->type(), CV_8UC1);
    EXPECT_EQ(max_abs_diff(*img, synthetic_image(k, SourceId::Right, 96, 64, false)), 0.0);
  }
  fs::remove_all(dir);
}

TEST(SessionRoundTrip, DroppedFramesCountedFromDeviceCounters) {
  const std::string dir = scratch_dir("drops");
  {
    auto w = SessionWriter::create(dir, small_options());
    ASSERT_TRUE(w.ok()) << w.error();
    int left_index[] = {0, 1, 4, 5, 6};   // 2 dropped
    int right_index[] = {0, 1, 2, 3, 9};  // 5 dropped
    for (int k = 0; k < 5; ++k) {
      StereoPair p = synthetic_pair(k);
      p.left.index = left_index[k];
      p.right.index = right_index[k];
      ASSERT_TRUE((*w)->write_pair(p).ok());
    }
    ASSERT_TRUE((*w)->close().ok());
  }
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->summary().dropped_left, 2);
  EXPECT_EQ((*r)->summary().dropped_right, 5);
  fs::remove_all(dir);
}

TEST(SessionWriterErrors, RefusesNonEmptyFolderAndWrongFrameSize) {
  const std::string dir = scratch_dir("busy");
  fs::create_directories(dir);
  { std::ofstream(fs::path(dir) / "something.txt") << "x"; }
  auto w = SessionWriter::create(dir, small_options());
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().find("not empty"), std::string::npos) << w.error();
  fs::remove_all(dir);

  auto w2 = SessionWriter::create(dir, small_options());
  ASSERT_TRUE(w2.ok()) << w2.error();
  StereoPair p = synthetic_pair(0, 30.0, 64, 48);
  Status s = (*w2)->write_pair(p);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().find("64x48"), std::string::npos) << s.error();
  // A session whose writes failed is not marked complete.
  EXPECT_FALSE((*w2)->close().ok());
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_TRUE((*r)->truncated());
  fs::remove_all(dir);
}

// HuffYUV BGR: the cheaper lossless encoding bench_recording measures for live recording;
// the reader is codec-agnostic, so a session written with it replays pixel-exactly.
TEST(SessionRoundTrip, HuffYuvBgrPixelExact) {
  const std::string dir = scratch_dir("hfyu");
  auto opt = small_options();
  opt.metadata.video.codec = "HFYU";
  {
    auto w = SessionWriter::create(dir, opt);
    ASSERT_TRUE(w.ok()) << w.error();
    for (int k = 0; k < 12; ++k) ASSERT_TRUE((*w)->write_pair(synthetic_pair(k)).ok());
    ASSERT_TRUE((*w)->close().ok());
  }
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->metadata().video.codec, "HFYU");
  SessionVideoReader video(*r, SourceId::Left);
  for (int k = 0; k < 12; ++k) {
    auto img = video.read(k);
    ASSERT_TRUE(img.ok()) << img.error();
    EXPECT_EQ(max_abs_diff(*img, synthetic_image(k, SourceId::Left)), 0.0) << "frame " << k;
  }
  fs::remove_all(dir);
}

// Rows reach the files on the Clock's flush interval (and on flush()), not only at close.
TEST(SessionWriterFlush, RowsReachTheFileOnTheClock) {
  const std::string dir = scratch_dir("flush");
  auto clock = std::make_shared<ManualClock>(5.0);
  auto w = SessionWriter::create(dir, small_options(), clock);
  ASSERT_TRUE(w.ok()) << w.error();
  auto rows = [&](const char* file) {
    std::ifstream in(fs::path(dir) / file);
    int n = 0;
    for (std::string l; std::getline(in, l);) ++n;
    return n - 1;  // header
  };
  ASSERT_TRUE((*w)->write_force({synthetic_force(0)}).ok());
  ASSERT_TRUE((*w)->write_pair(synthetic_pair(0)).ok());
  EXPECT_EQ(rows("force.csv"), 0);  // buffered
  clock->advance_s(0.6);
  ASSERT_TRUE((*w)->write_force({synthetic_force(1)}).ok());
  EXPECT_EQ(rows("force.csv"), 2);
  EXPECT_EQ(rows("frames.csv"), 1);
  ASSERT_TRUE((*w)->write_force({synthetic_force(2)}).ok());
  EXPECT_EQ(rows("force.csv"), 2);
  ASSERT_TRUE((*w)->flush().ok());
  EXPECT_EQ(rows("force.csv"), 3);
  auto r = SessionReader::open(dir);  // readable mid-recording, counts checkpointed
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_TRUE((*r)->truncated());
  EXPECT_EQ((*r)->metadata().force_samples, 3);
  EXPECT_EQ((*r)->force_count(), 3);
  ASSERT_TRUE((*w)->close().ok());
  fs::remove_all(dir);
}

// `palpation surface` on the real laparoscopic clip in ../shared/data (label realdata; skips
// with a message when the folder is absent). The clip has no truth, so what is checked is what
// can be without it (issue 13): a click on the specular highlight is refused and leaves no
// files; on the clicks of docs/surface.md ("Real clip") every frame of every template is ok,
// reacquired or lost, and no sample is ok where the tracker's own click checks would refuse a
// click (a mostly saturated, i.e. specular, patch; a flat one; one reaching out of the image). The ok counts of the two gallbladder
// templates are pinned loosely (148 each when measured) so that a regression to "everything
// lost" shows.
#include "cli/commands.h"
#include "surface_cli.h"
#include "file_text.h"

#include <core/csv.h>
#include <core/numbers.h>
#include <hal/session/json.h>
#include <surface/surface_tracker.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>
#include <map>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace palpation;

namespace {

const std::string kClip = std::string(PALPATION_SHARED_DATA_DIR) + "/laparoscopic_mono_clip_rvimlab/endo.mp4";

using CliRun = test::SurfaceCliRun;
using test::surface_cli;
fs::path scratch(const std::string& name) { return test::surface_scratch(name); }

struct Row {
  std::int64_t frame = 0, templ = 0;
  double x = 0, y = 0, score = 0;
  std::string status;
};

std::vector<Row> read_tracks(const fs::path& file) {
  std::istringstream lines(test::slurp(file));
  std::string line;
  std::getline(lines, line);
  std::vector<Row> rows;
  while (std::getline(lines, line)) {
    const auto f = csv::split(line);
    if (f.size() != 9u) {
      ADD_FAILURE() << "not 9 fields: " << line;
      continue;
    }
    Row r;
    EXPECT_TRUE(numbers::parse_int64(f[0], r.frame)) << line;
    EXPECT_TRUE(numbers::parse_int64(f[2], r.templ)) << line;
    r.status = f[8];
    if (r.status != "lost") {
      r.x = numbers::parse_double(f[3]).value_or(NAN);
      r.y = numbers::parse_double(f[4]).value_or(NAN);
      r.score = numbers::parse_double(f[7]).value_or(NAN);
    }
    rows.push_back(r);
  }
  return rows;
}

TEST(SurfaceRealClip, RefusesTheSpecularHighlight) {
  if (!fs::exists(kClip)) GTEST_SKIP() << kClip << " is absent";
  const fs::path out = scratch("specular");
  const CliRun r = surface_cli({"--video", kClip, "--click", "700,420", "--out", out.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("specular"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out / "tracks.csv"));
}

TEST(SurfaceRealClip, NoOkOnSpecularOrFlatPatches) {
  if (!fs::exists(kClip)) GTEST_SKIP() << kClip << " is absent";
  const fs::path out = scratch("clip");
  const CliRun r = surface_cli({"--video", kClip, "--click", "690,180;720,260;250,250;350,180;150,400;1000,420",
                                "--pairs", "0-1,2-3", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = read_tracks(out / "tracks.csv");
  cv::VideoCapture video(kClip);
  ASSERT_TRUE(video.isOpened());
  std::map<std::int64_t, std::vector<const Row*>> by_frame;
  for (const Row& row : rows) by_frame[row.frame].push_back(&row);
  ASSERT_EQ(rows.size(), 250u * 6u);  // every frame, every template: ok, reacquired or lost

  // The tracker's own click checks (border, specular share, texture) on every ok position: an
  // ok where a click would be refused is an ok on a spot the tracker cannot vouch for.
  const auto checker = surface::SurfaceTracker::create({});
  ASSERT_TRUE(checker.ok()) << checker.error();
  const surface::SurfaceTrackerOptions defaults;
  const int half = defaults.template_size_px / 2;
  std::map<std::int64_t, int> ok_count;
  double worst_saturated = 0, flattest_sd = 1e9;
  int refused_ok = 0;
  cv::Mat bgr, grey;
  for (std::int64_t k = 0; video.read(bgr); ++k) {
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    for (const Row* row : by_frame[k]) {
      EXPECT_TRUE(row->status == "ok" || row->status == "reacquired" || row->status == "lost") << row->status;
      if (row->status == "lost") continue;
      ++ok_count[row->templ];
      ASSERT_TRUE(std::isfinite(row->x) && std::isfinite(row->y)) << "frame " << k;
      if (const auto st = checker->check_template(grey, {row->x, row->y}); !st) {
        ++refused_ok;
        ADD_FAILURE() << "template " << row->templ << " ok at frame " << k << " where a click is refused: " << st.error();
        continue;
      }
      const cv::Rect box(cvRound(row->x) - half, cvRound(row->y) - half, 2 * half, 2 * half);
      const cv::Mat patch = grey(box & cv::Rect(0, 0, grey.cols, grey.rows));
      const double saturated = cv::countNonZero(patch >= defaults.saturation_level) / static_cast<double>(patch.total());
      cv::Scalar mean, sd;
      cv::meanStdDev(patch, mean, sd);
      worst_saturated = std::max(worst_saturated, saturated);
      flattest_sd = std::min(flattest_sd, sd[0]);
    }
  }
  std::printf("[ real clip ] ok frames per template: %d %d %d %d %d %d; %d ok where a click is refused; worst "
              "saturated share %.3f, lowest patch SD %.1f grey levels\n",
              ok_count[0], ok_count[1], ok_count[2], ok_count[3], ok_count[4], ok_count[5], refused_ok, worst_saturated,
              flattest_sd);
  EXPECT_GE(ok_count[0], 100);
  EXPECT_GE(ok_count[1], 100);
  const auto summary = hal::json::parse(test::slurp(out / "summary.json"));
  ASSERT_TRUE(summary.ok()) << summary.error();
}

}  // namespace

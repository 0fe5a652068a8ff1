// palpation analyze --log on synthetic logs with known truth, and on bad input.
#include "../../src/stiffness/tests/synthetic_palpation.h"
#include "file_text.h"

#include "cli/commands.h"

#include <hal/session/json.h>

#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using palpation::test::slurp;
namespace syn = palpation::stiffness::synthetic;
using palpation::cli::run_analyze;

namespace {

struct Run {
  int code = -1;
  std::string out, err;
};

Run analyze(const std::vector<std::string>& args) {
  std::ostringstream o, e;
  Run r;
  r.code = run_analyze(args, o, e);
  r.out = o.str();
  r.err = e.str();
  return r;
}

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("palpation_analyze_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path write_log(const fs::path& dir, const syn::Session& s) {
  const fs::path p = dir / "LOG.csv";
  std::ofstream f(p);
  palpation::stiffness::write_palpation_log_csv(f, s.log);
  return p;
}

std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (!line.empty() && line.back() == ',') f.emplace_back();
    rows.push_back(f);
  }
  return rows;
}

}  // namespace

TEST(AnalyzeLog, OvalPhantomWritesAllFilesWithTheStiffPointsAndOneRegion) {
  const fs::path dir = temp_dir("oval");
  syn::Options o;
  o.seed = 11;
  const auto s = syn::generate(o);
  const fs::path log = write_log(dir, s);
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar(90, 110, 160));
  cv::imwrite((dir / "image.png").string(), image);
  const auto r = analyze({"--log", log.string(), "--image", (dir / "image.png").string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f : {"points.csv", "summary.json", "map.png", "force_depth.png"}) EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;

  const auto rows = csv_rows(slurp(dir / "out" / "points.csv"));
  ASSERT_EQ(rows.size(), s.presses.size() + 1);
  EXPECT_EQ(rows[0].size(), 16u);
  EXPECT_EQ(rows[0][0], "point");
  EXPECT_EQ(rows[0][14], "flag");
  EXPECT_EQ(rows[0][15], "elastic_depth_mm");  // appended (issue 9): the columns before it keep their places
  int correct = 0;
  for (std::size_t i = 0; i < s.presses.size(); ++i) {
    ASSERT_EQ(rows[i + 1].size(), 16u) << i;
    EXPECT_GT(std::stod(rows[i + 1][15]), 0.0) << i;
    EXPECT_NEAR(std::stod(rows[i + 1][1]), s.presses[i].contact_px.x, 3.0);
    EXPECT_NEAR(std::stod(rows[i + 1][2]), s.presses[i].contact_px.y, 3.0);
    correct += (rows[i + 1][13] == (s.presses[i].stiff ? "stiff" : "soft")) ? 1 : 0;
  }
  EXPECT_GE(correct, static_cast<int>(s.presses.size()) - 1);

  const std::string summary = slurp(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"contrast\": true"), std::string::npos) << summary;
  const auto doc = palpation::hal::json::parse(summary);
  ASSERT_TRUE(doc.ok()) << doc.error();
  ASSERT_FALSE(doc->at("regions").empty());
  const auto& polygon = doc->at("regions").at(0).at("polygon");
  ASSERT_GE(polygon.size(), 3u);
  EXPECT_EQ(polygon.at(0).size(), 2u);  // [x, y] pixel pairs
  EXPECT_TRUE(polygon.at(0).at(0).is_number());
  EXPECT_NE(summary.find("\"rectangle\": {"), std::string::npos);
  EXPECT_NE(summary.find("\"label\": \"stiff\""), std::string::npos);
  const cv::Mat map = cv::imread((dir / "out" / "map.png").string());
  EXPECT_EQ(map.size(), image.size());
  EXPECT_GT(cv::norm(map, image, cv::NORM_L1), 0.0);  // something was drawn
  fs::remove_all(dir);
}

TEST(AnalyzeLog, HomogeneousPhantomSaysNoContrastAndDrawsNoRegion) {
  const fs::path dir = temp_dir("none");
  syn::Options o;
  o.shape = syn::Shape::None;
  o.seed = 4;
  const auto r = analyze({"--log", write_log(dir, syn::generate(o)).string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string summary = slurp(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"contrast\": false"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"regions\": []"), std::string::npos);
  EXPECT_NE(summary.find("\"rectangle\": null"), std::string::npos);
  const auto rows = csv_rows(slurp(dir / "out" / "points.csv"));
  for (std::size_t i = 1; i < rows.size(); ++i) EXPECT_EQ(rows[i][13], "none");
  fs::remove_all(dir);
}

TEST(AnalyzeLog, WeakAndDoublePressesAreFlagged) {
  const fs::path dir = temp_dir("flags");
  syn::Options o;
  o.seed = 5;
  o.peak_override_n = {std::nan(""), 2.0, 10.5};  // press 2 never reaches 4 N, press 3 too hard
  o.double_press_index = 4;
  const auto r = analyze({"--log", write_log(dir, syn::generate(o)).string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = csv_rows(slurp(dir / "out" / "points.csv"));
  ASSERT_GE(rows.size(), 6u);
  EXPECT_NE(rows[2][14].find("weak"), std::string::npos) << rows[2][14];
  EXPECT_EQ(rows[2][13], "none");
  EXPECT_EQ(rows[2][6], "");  // no depth shown for a rejected press
  EXPECT_NE(rows[3][14].find("too_hard"), std::string::npos) << rows[3][14];
  EXPECT_NE(rows[5][14].find("double_press"), std::string::npos) << rows[5][14];
  EXPECT_NE(r.err.find("weak"), std::string::npos);
  fs::remove_all(dir);
}

TEST(AnalyzeLog, NoPressesGivesSensibleEmptyOutput) {
  const fs::path dir = temp_dir("nopress");
  std::ofstream(dir / "LOG.csv") << "time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px\n";
  {
    std::ofstream f(dir / "LOG.csv", std::ios::app);
    for (int i = 0; i < 500; ++i) f << i * 0.002 << "," << 0.3 + 0.01 * ((i * 7) % 5 - 2) << ",1,2,100,320,240\n";
  }
  const auto r = analyze({"--log", (dir / "LOG.csv").string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string summary = slurp(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"points\": 0"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"status\": \"no_presses\""), std::string::npos);
  EXPECT_NE(summary.find("\"regions\": []"), std::string::npos);
  EXPECT_NE(r.out.find("no presses found"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(AnalyzeLog, OnePointSaysNoGrouping) {
  const fs::path dir = temp_dir("one");
  syn::Options o;
  o.cols = 1;
  o.rows = 1;
  const auto r = analyze({"--log", write_log(dir, syn::generate(o)).string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("1 point: no grouping"), std::string::npos) << r.out;
  const std::string summary = slurp(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"contrast\": false"), std::string::npos);
  EXPECT_NE(summary.find("\"regions\": []"), std::string::npos);
  fs::remove_all(dir);
}

TEST(AnalyzeLog, MissingColumnIsAOneLineError) {
  const fs::path dir = temp_dir("col");
  std::ofstream(dir / "LOG.csv") << "time_s,force_N,tool_x_mm,tool_y_mm,u_px,v_px\n0,0,0,0,0,0\n";
  const auto r = analyze({"--log", (dir / "LOG.csv").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("missing column tool_z_mm"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1);
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
  fs::remove_all(dir);
}

TEST(AnalyzeLog, NaNAndUnsortedDuplicateRowsAreRepairedWithWarnings) {
  const fs::path dir = temp_dir("repair");
  syn::Options o;
  o.seed = 11;
  auto s = syn::generate(o);
  s.log.force_n[100] = std::nan("");
  s.log.force_n[200] = HUGE_VAL;
  s.log.tool_mm[300].x = std::nan("");
  std::swap(s.log.time_s[400], s.log.time_s[401]);
  std::swap(s.log.force_n[400], s.log.force_n[401]);
  s.log.time_s.insert(s.log.time_s.begin() + 500, s.log.time_s[500]);  // duplicate row
  s.log.force_n.insert(s.log.force_n.begin() + 500, s.log.force_n[500]);
  s.log.tool_mm.insert(s.log.tool_mm.begin() + 500, s.log.tool_mm[500]);
  s.log.image_px.insert(s.log.image_px.begin() + 500, s.log.image_px[500]);
  const auto r = analyze({"--log", write_log(dir, s).string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("non-finite force_N dropped"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sorted by time"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("duplicate time_s"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("interpolated"), std::string::npos) << r.err;
  EXPECT_NE(slurp(dir / "out" / "summary.json").find("\"contrast\": true"), std::string::npos);
  fs::remove_all(dir);
}

TEST(AnalyzeLog, BadOptionsAreUsageErrors) {
  EXPECT_EQ(analyze({"--out", "/tmp/x"}).code, 2);
  EXPECT_EQ(analyze({"--log", "a.csv", "--session", "b", "--out", "/tmp/x"}).code, 2);
  auto r = analyze({"--log", "/nonexistent/LOG.csv", "--out", "/tmp/x"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cannot open"), std::string::npos);
  r = analyze({"--log", "a.csv", "--feature", "colour", "--out", "/tmp/x"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--feature"), std::string::npos);
  r = analyze({"--log", "a.csv", "--k", "1", "--out", "/tmp/x"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(analyze({"--help"}).code, 0);
}

TEST(AnalyzeLog, IdenticalPressesGiveNoContrast) {
  const fs::path dir = temp_dir("same");
  syn::Options o;
  o.cols = 1;
  o.rows = 1;
  o.force_noise_n = 0;
  o.position_noise_mm = 0;
  o.pixel_noise_px = 0;
  o.operator_error_n = 0;
  o.tissue_cv = 0;
  const auto one = syn::generate(o);
  // The same press five times over (the image position moves so the points are distinct).
  syn::Session s;
  const double period = one.log.time_s.back() + 0.002;
  for (int r = 0; r < 5; ++r)
    for (std::size_t i = 0; i < one.log.size(); ++i) {
      s.log.time_s.push_back(one.log.time_s[i] + r * period);
      s.log.force_n.push_back(one.log.force_n[i]);
      s.log.tool_mm.push_back(one.log.tool_mm[i]);
      s.log.image_px.push_back(one.log.image_px[i] + cv::Point2d(60.0 * r, 0));
    }
  const auto r = analyze({"--log", write_log(dir, s).string(), "--out", (dir / "out").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("5 presses"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("no contrast"), std::string::npos) << r.out;
  const std::string summary = slurp(dir / "out" / "summary.json");
  EXPECT_NE(summary.find("\"contrast\": false"), std::string::npos);
  EXPECT_NE(summary.find("\"regions\": []"), std::string::npos);
  fs::remove_all(dir);
}

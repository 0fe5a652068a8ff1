#include <stiffness/palpation_log.h>

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

using namespace palpation::stiffness;

namespace {
PalpationLog ramp(int n) {
  PalpationLog l;
  for (int i = 0; i < n; ++i) {
    l.time_s.push_back(i * 0.01);
    l.force_n.push_back(i * 0.1);
    l.tool_mm.emplace_back(i, 2.0 * i, 100.0);
    l.image_px.emplace_back(10.0 + i, 20.0);
  }
  return l;
}
bool has(const std::vector<std::string>& w, const std::string& s) {
  for (const auto& x : w)
    if (x.find(s) != std::string::npos) return true;
  return false;
}
}  // namespace

TEST(ReadLog, ParsesColumnsInAnyOrderAndKeepsMissingAsNaN) {
  std::istringstream in("u_px,v_px,time_s,extra,force_N,tool_x_mm,tool_y_mm,tool_z_mm\n"
                        "1,2,0.5,x,3.5,4,5,6\n"
                        "1,2,0.6,x,nan,4,,6\n");
  auto r = read_palpation_log_csv(in);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_DOUBLE_EQ(r->time_s[0], 0.5);
  EXPECT_DOUBLE_EQ(r->force_n[0], 3.5);
  EXPECT_DOUBLE_EQ(r->tool_mm[0].z, 6);
  EXPECT_DOUBLE_EQ(r->image_px[0].x, 1);
  EXPECT_TRUE(std::isnan(r->force_n[1]));
  EXPECT_TRUE(std::isnan(r->tool_mm[1].y));
}

TEST(ReadLog, MissingColumnAndShortRowAreErrors) {
  std::istringstream a("time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px\n0,0,0,0,0,0\n");
  auto r = read_palpation_log_csv(a, "x.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), "x.csv: missing column v_px");
  std::istringstream b("time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px\n0,0,0,0,0,0\n");
  r = read_palpation_log_csv(b, "x.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("line 2"), std::string::npos) << r.error();
  std::istringstream c("");
  EXPECT_FALSE(read_palpation_log_csv(c).ok());
}

TEST(ReadLog, RoundTripsThroughTheWriter) {
  const auto l = ramp(20);
  std::stringstream s;
  write_palpation_log_csv(s, l);
  auto r = read_palpation_log_csv(s);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->size(), 20u);
  EXPECT_DOUBLE_EQ(r->tool_mm[7].y, 14.0);
}

TEST(PrepareLog, SortsDropsDuplicatesAndNonFiniteForce) {
  auto l = ramp(30);
  std::swap(l.time_s[3], l.time_s[4]);
  l.time_s[10] = l.time_s[9];
  l.force_n[15] = std::nan("");
  l.force_n[16] = -HUGE_VAL;
  auto r = prepare_log(l);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->log.size(), 27u);
  for (std::size_t i = 1; i < r->log.size(); ++i) EXPECT_GT(r->log.time_s[i], r->log.time_s[i - 1]);
  for (double f : r->log.force_n) EXPECT_TRUE(std::isfinite(f));
  EXPECT_TRUE(has(r->warnings, "sorted by time"));
  EXPECT_TRUE(has(r->warnings, "1 rows with a duplicate time_s"));
  EXPECT_TRUE(has(r->warnings, "2 rows with a non-finite force_N"));
}

TEST(PrepareLog, BridgesShortPositionGapsAndDropsLongOnes) {
  auto l = ramp(60);
  l.tool_mm[5].x = std::nan("");
  l.tool_mm[6].x = std::nan("");
  for (int i = 20; i < 50; ++i) l.tool_mm[static_cast<std::size_t>(i)].z = std::nan("");  // 0.3 s gap
  auto r = prepare_log(l);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->log.size(), 30u);
  EXPECT_NEAR(r->log.tool_mm[5].x, 5.0, 1e-9);  // linear in time
  EXPECT_NEAR(r->log.tool_mm[6].x, 6.0, 1e-9);
  EXPECT_TRUE(has(r->warnings, "interpolated"));
  EXPECT_TRUE(has(r->warnings, "30 rows without a usable tool position dropped"));
}

TEST(PrepareLog, FailsWhenNothingIsLeft) {
  auto l = ramp(5);
  EXPECT_FALSE(prepare_log(l).ok());  // too short
  l = ramp(50);
  for (auto& f : l.force_n) f = std::nan("");
  auto r = prepare_log(l);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("force_N"), std::string::npos);
  EXPECT_FALSE(prepare_log(PalpationLog{}).ok());
}

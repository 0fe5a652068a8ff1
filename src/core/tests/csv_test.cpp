// core/csv.h: the field splitting, trimming, quoting and error text every CSV reader uses.
#include <core/csv.h>

#include <gtest/gtest.h>

namespace palpation::csv {
namespace {

TEST(Csv, SplitsAtEveryCommaAndDropsTheLinesCr) {
  const auto f = split("a,,b,\r");
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0], "a");
  EXPECT_EQ(f[1], "");
  EXPECT_EQ(f[2], "b");
  EXPECT_EQ(f[3], "");
  EXPECT_EQ(split("").size(), 1u);
  const auto t = split(" time_s ,\tforce_N", /*trim_fields=*/true);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0], "time_s");
  EXPECT_EQ(t[1], "force_N");
  EXPECT_EQ(split(" x ")[0], " x ");  // untrimmed unless asked
}

TEST(Csv, QuotedFieldsKeepAnErrorOnOneReadableLine) {
  EXPECT_EQ(quote(std::string("a\nb\xff", 4)), "'a?b?'");
  EXPECT_EQ(quote(std::string(40, 'x')), "'" + std::string(32, 'x') + "...'");
  EXPECT_EQ(without_bom("\xEF\xBB\xBFtime_s"), "time_s");
  EXPECT_EQ(trim(" \t1.5\r "), "1.5");
}

}  // namespace
}  // namespace palpation::csv

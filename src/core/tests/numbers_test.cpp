// core/numbers.h: strict parsing and C-locale formatting that no locale changes.
#include <core/numbers.h>

#include <gtest/gtest.h>

#include <clocale>
#include <cmath>
#include <limits>
#include <locale>
#include <string>

namespace palpation::numbers {
namespace {

struct CommaNumpunct : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(Numbers, ParsesWholeFiniteNumbersOnly) {
  double d = 0;
  EXPECT_TRUE(parse_double("0.5", d));
  EXPECT_EQ(d, 0.5);
  EXPECT_TRUE(parse_double("-1e-3", d));
  EXPECT_EQ(d, -1e-3);
  for (const char* bad : {"", " 1", "1 ", "+1", "0,5", "1.5x", "nan", "inf", "1e400", "--1", "0x10"})
    EXPECT_FALSE(parse_double(bad, d)) << bad;
  std::int64_t i = 0;
  EXPECT_TRUE(parse_int64("-9223372036854775808", i));
  EXPECT_EQ(i, std::numeric_limits<std::int64_t>::min());
  EXPECT_FALSE(parse_int64("9223372036854775808", i));
  EXPECT_FALSE(parse_int64("1.0", i));
  std::uint64_t u = 0;
  EXPECT_TRUE(parse_uint64("18446744073709551615", u));
  EXPECT_EQ(u, std::numeric_limits<std::uint64_t>::max());
  EXPECT_FALSE(parse_uint64("-1", u));
}

TEST(Numbers, FormatsAsTheCLocale) {
  EXPECT_EQ(format_fixed(0.5, 3), "0.500");
  EXPECT_EQ(format_fixed(-0.00001, 4), "-0.0000");
  EXPECT_EQ(format_fixed(std::nan(""), 2), "");
  EXPECT_EQ(format_general(1234567.0, 6), "1.23457e+06");
  EXPECT_EQ(format_general(0.0001234, 3), "0.000123");
  EXPECT_EQ(format_round_trip(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(format_round_trip(std::numeric_limits<double>::infinity()), "");
}

TEST(Numbers, NoLocaleChangesThem) {
  const std::string c_before = std::setlocale(LC_ALL, nullptr);
  const std::locale cpp_before;
  bool c_comma = false;
  for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8"})
    if (std::setlocale(LC_ALL, name)) {
      c_comma = true;
      break;
    }
  std::locale::global(std::locale(std::locale::classic(), new CommaNumpunct));
  double d = 0;
  const bool parsed = parse_double("1234.5", d);
  const std::string fixed = format_fixed(1234.5, 2), general = format_general(1234.5, 6),
                    shortest = format_round_trip(1234.5);
  const bool comma_refused = !parse_double("1234,5", d) || d != 1234.5;
  std::locale::global(cpp_before);
  std::setlocale(LC_ALL, c_before.c_str());
  if (!c_comma) std::printf("(no decimal-comma C locale installed: the C++ global locale only)\n");
  EXPECT_TRUE(parsed);
  EXPECT_TRUE(comma_refused);
  EXPECT_EQ(fixed, "1234.50");
  EXPECT_EQ(general, "1234.5");
  EXPECT_EQ(shortest, "1234.5");
}

}  // namespace
}  // namespace palpation::numbers

#pragma once
// Numbers in files, options and messages, the same in every locale: a German lab's process
// (setlocale LC_NUMERIC de_DE, or a C++ global locale) writes and reads 0.5, never 0,5.
// Everything goes through std::to_chars / std::from_chars, which ignore both locales; no
// strtod, printf("%f") or ostream << double for data.

#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <limits>
#include <type_traits>

namespace palpation::numbers {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;

namespace detail {
template <class P, class = void>
struct has_z : std::false_type {};
template <class P>
struct has_z<P, std::void_t<decltype(std::declval<P>().z)>> : std::true_type {};
}  // namespace detail

// Every coordinate of a 2-D or 3-D point (members x, y and maybe z: cv::Point2d, cv::Point3d)
// is finite; a point with a NaN coordinate means "not measured".
template <class Point>
bool finite_point(const Point& p) {
  if constexpr (detail::has_z<Point>::value)
    return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
  else
    return std::isfinite(p.x) && std::isfinite(p.y);
}

// The whole text is one finite number in C syntax ("0.5", "-1e-3", "12"): no blanks, no '+',
// no "nan"/"inf", nothing after it. Out of double range is refused.
inline bool parse_double(std::string_view s, double& out) {
  if (s.empty()) return false;
  double v = 0.0;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v, std::chars_format::general);
  if (r.ec != std::errc() || r.ptr != end || !std::isfinite(v)) return false;
  out = v;
  return true;
}
inline std::optional<double> parse_double(std::string_view s) {
  double v = 0.0;
  if (!parse_double(s, v)) return std::nullopt;
  return v;
}

// Whole text, base 10, in range ("-3", "42"; no '+', no blanks).
inline bool parse_int64(std::string_view s, std::int64_t& out) {
  if (s.empty()) return false;
  std::int64_t v = 0;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v, 10);
  if (r.ec != std::errc() || r.ptr != end) return false;
  out = v;
  return true;
}
inline bool parse_uint64(std::string_view s, std::uint64_t& out) {
  if (s.empty()) return false;
  std::uint64_t v = 0;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v, 10);
  if (r.ec != std::errc() || r.ptr != end) return false;
  out = v;
  return true;
}

// As printf("%.*f", digits, v) in the C locale ("-0.0000" included); "" for NaN/inf.
inline std::string format_fixed(double v, int digits) {
  if (!std::isfinite(v)) return "";
  char buf[400];  // 1e308 in fixed notation
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, digits);
  if (r.ec != std::errc()) return "";
  return std::string(buf, r.ptr);
}

// As printf("%.*g", precision, v) in the C locale; "" for NaN/inf.
inline std::string format_general(double v, int precision = 6) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, precision);
  if (r.ec != std::errc()) return "";
  return std::string(buf, r.ptr);
}

// The shortest text that reads back to exactly v ("0.1", "1e+300"); "" for NaN/inf.
inline std::string format_round_trip(double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  if (r.ec != std::errc()) return "";
  return std::string(buf, r.ptr);
}

}  // namespace palpation::numbers

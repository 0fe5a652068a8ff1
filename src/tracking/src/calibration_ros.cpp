// Parser for the YAML subset of ROS camera_info files (camera_calibration_parsers):
//   image_width: 640
//   camera_name: left
//   camera_matrix:
//     rows: 3
//     cols: 3
//     data: [ 700.0, 0.0, 320.0,
//             0.0, 700.0, 240.0, 0.0, 0.0, 1.0 ]
// Top-level `key: scalar`, or `key:` followed by an indented block of `key: value` lines;
// flow lists may continue over several lines; `#` starts a comment. Nothing else of YAML.
#include "tracking/calibration_io.h"

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <map>
#include <sstream>

namespace palpation::tracking {
namespace {

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string strip_comment(const std::string& line) {
  bool quoted = false;
  char quote = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == quote) quoted = false;
    } else if (ch == '"' || ch == '\'') {
      quoted = true;
      quote = ch;
    } else if (ch == '#') {
      return line.substr(0, i);
    }
  }
  return line;
}

std::string unquote(const std::string& s) {
  if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'') && s.back() == s.front()) return s.substr(1, s.size() - 2);
  return s;
}

// Flat "block.key" -> raw value text.
Result<std::map<std::string, std::string>> parse_lines(const std::string& text) {
  using R = Result<std::map<std::string, std::string>>;
  std::map<std::string, std::string> values;
  std::istringstream in(text);
  std::string raw, block, pending_key, pending_value;
  int line_no = 0;
  bool in_list = false;
  bool any = false;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = strip_comment(raw);
    if (in_list) {
      pending_value += " " + trim(line);
      if (line.find(']') != std::string::npos) {
        values[pending_key] = trim(pending_value);
        in_list = false;
      }
      continue;
    }
    const std::string t = trim(line);
    if (t.empty() || t == "---" || t.rfind("%YAML", 0) == 0) continue;
    const bool indented = std::isspace(static_cast<unsigned char>(line[0])) != 0;
    const auto colon = t.find(':');
    if (colon == std::string::npos || colon == 0)
      return R::failure("line " + std::to_string(line_no) + " is not 'key: value'");
    const std::string key = trim(t.substr(0, colon));
    const std::string value = trim(t.substr(colon + 1));
    std::string full;
    if (indented) {
      if (block.empty()) return R::failure("line " + std::to_string(line_no) + " is indented outside a block");
      full = block + "." + key;
    } else {
      full = key;
      block = value.empty() ? key : std::string();
      if (value.empty()) {
        any = true;
        continue;
      }
    }
    any = true;
    if (!value.empty() && value.front() == '[' && value.find(']') == std::string::npos) {
      in_list = true;
      pending_key = full;
      pending_value = value;
      continue;
    }
    values[full] = value;
  }
  if (in_list) return R::failure(pending_key + ": list not closed with ']'");
  if (!any) return R::failure("empty file");
  return values;
}

Result<double> to_number(const std::string& s, const std::string& key) {
  const std::string t = trim(s);
  if (t.empty()) return Result<double>::failure(key + " is empty");
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || *end != '\0' || errno == ERANGE)
    return Result<double>::failure(key + ": '" + t + "' is not a number");
  return v;
}

Result<cv::Mat> to_matrix(const std::map<std::string, std::string>& v, const std::string& name, int want_rows,
                          int want_cols) {
  using R = Result<cv::Mat>;
  auto get = [&](const std::string& k) -> const std::string* {
    auto it = v.find(name + "." + k);
    return it == v.end() ? nullptr : &it->second;
  };
  const std::string* rows_s = get("rows");
  const std::string* cols_s = get("cols");
  const std::string* data_s = get("data");
  if (!rows_s || !cols_s || !data_s) return R::failure(name + " is missing or lacks rows/cols/data");
  auto rows = to_number(*rows_s, name + ".rows");
  if (!rows) return R::failure(rows.error());
  auto cols = to_number(*cols_s, name + ".cols");
  if (!cols) return R::failure(cols.error());
  const std::string d = trim(*data_s);
  if (d.size() < 2 || d.front() != '[' || d.back() != ']') return R::failure(name + ".data is not a [list]");
  std::vector<double> numbers;
  std::stringstream items(d.substr(1, d.size() - 2));
  std::string item;
  while (std::getline(items, item, ',')) {
    if (trim(item).empty() && numbers.empty() && items.eof()) break;  // "[]"
    auto x = to_number(item, name + ".data");
    if (!x) return R::failure(x.error());
    numbers.push_back(*x);
  }
  const int r = static_cast<int>(*rows), c = static_cast<int>(*cols);
  if (r <= 0 || c <= 0 || static_cast<std::size_t>(r) * static_cast<std::size_t>(c) != numbers.size())
    return R::failure(name + ": " + std::to_string(numbers.size()) + " values for " + std::to_string(r) + "x" +
                      std::to_string(c));
  if ((want_rows > 0 && r != want_rows) || (want_cols > 0 && c != want_cols))
    return R::failure(name + " is " + std::to_string(r) + "x" + std::to_string(c) + ", expected " +
                      std::to_string(want_rows) + "x" + std::to_string(want_cols));
  cv::Mat m(r, c, CV_64F);
  for (int k = 0; k < r * c; ++k) m.at<double>(k / c, k % c) = numbers[static_cast<std::size_t>(k)];
  return m;
}

}  // namespace

Result<RosCameraInfo> parse_ros_camera_info(const std::string& text) {
  using R = Result<RosCameraInfo>;
  auto values = parse_lines(text);
  if (!values) return R::failure(values.error());
  const auto& v = *values;
  RosCameraInfo info;
  auto size_of = [&](const char* key) -> Result<int> {
    auto it = v.find(key);
    if (it == v.end()) return Result<int>::failure(std::string(key) + " is missing (not a ROS camera_info file?)");
    auto n = to_number(it->second, key);
    if (!n) return Result<int>::failure(n.error());
    if (*n < 1 || *n > 100000 || *n != static_cast<int>(*n))
      return Result<int>::failure(std::string(key) + " is not a positive integer");
    return static_cast<int>(*n);
  };
  auto w = size_of("image_width");
  if (!w) return R::failure(w.error());
  auto h = size_of("image_height");
  if (!h) return R::failure(h.error());
  info.image_size = cv::Size(*w, *h);
  if (auto it = v.find("camera_name"); it != v.end()) info.camera_name = unquote(it->second);
  if (auto it = v.find("distortion_model"); it != v.end()) info.distortion_model = unquote(it->second);
  if (!info.distortion_model.empty() && info.distortion_model != "plumb_bob" &&
      info.distortion_model != "rational_polynomial")
    return R::failure("distortion_model '" + info.distortion_model + "' is not supported (plumb_bob, rational_polynomial)");
  auto K = to_matrix(v, "camera_matrix", 3, 3);
  if (!K) return R::failure(K.error());
  auto D = to_matrix(v, "distortion_coefficients", 1, -1);
  if (!D) return R::failure(D.error());
  auto Rm = to_matrix(v, "rectification_matrix", 3, 3);
  if (!Rm) return R::failure(Rm.error());
  auto P = to_matrix(v, "projection_matrix", 3, 4);
  if (!P) return R::failure(P.error());
  info.K = *K;
  info.D = *D;
  info.R = *Rm;
  info.P = *P;
  const int n = info.D.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    return R::failure("distortion_coefficients has " + std::to_string(n) + " values (4, 5, 8, 12 or 14 expected)");
  return info;
}

}  // namespace palpation::tracking

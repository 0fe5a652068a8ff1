// ROS camera_info YAML (camera_calibration_parsers layout), read with yaml-cpp:
//   image_width: 640
//   image_height: 480
//   camera_name: left
//   camera_matrix:
//     rows: 3
//     cols: 3
//     data: [ 700.0, 0.0, 320.0, 0.0, 700.0, 240.0, 0.0, 0.0, 1.0 ]
//   distortion_model: plumb_bob
//   distortion_coefficients: {rows: 1, cols: 5, data: [...]}
//   rectification_matrix: ...   projection_matrix: ... (3x4)
// Any valid YAML spelling of that is accepted (block or flow style, comments, anchors and
// aliases, quoted scalars, a leading %YAML / --- ...). Numbers are read from the scalar text
// with numbers::parse_double (std::from_chars), so the process or C++ global locale cannot
// change them (yaml-cpp 0.7's as<double>() reads through a stringstream in the global locale).
#include "tracking/calibration_io.h"

#include <core/numbers.h>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <map>
#include <optional>
#include <string_view>
#include <vector>

namespace palpation::tracking {
namespace {

// "line N: " for a node or exception mark (yaml-cpp counts from 0; null marks give "").
std::string at(const YAML::Mark& mark) {
  if (mark.line < 0) return std::string();
  return "line " + std::to_string(mark.line + 1) + ": ";
}

// Text from the file as it appears in an error message: one line (control characters as
// \xNN), at most `max` characters.
std::string printable(const std::string& s, std::size_t max = 40) {
  std::string out;
  for (char ch : s) {
    if (out.size() >= max) {
      out += "...";
      break;
    }
    const auto u = static_cast<unsigned char>(ch);
    if (u < 0x20 || u == 0x7f) {
      static const char hex[] = "0123456789abcdef";
      out += "\\x";
      out += hex[u >> 4];
      out += hex[u & 15];
    } else {
      out += ch;
    }
  }
  return out;
}

// A value quoted in an error message.
std::string shown(const std::string& s) { return "'" + printable(s) + "'"; }

const char* kind(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "empty";
    case YAML::NodeType::Scalar: return "a scalar";
    case YAML::NodeType::Sequence: return "a sequence";
    case YAML::NodeType::Map: return "a map";
    default: return "undefined";
  }
}

// A YAML number (decimal, optional sign, exponent) that is finite; anything else is refused.
std::optional<double> parse_number(const std::string& text) {
  std::string_view s = text;
  if (!s.empty() && s.front() == '+') {  // YAML allows a leading '+'; numbers::parse_double does not
    s.remove_prefix(1);
    if (!s.empty() && (s.front() == '+' || s.front() == '-')) return std::nullopt;
  }
  return numbers::parse_double(s);
}

// The map's scalar keys -> (where the key is, value); a key given twice is an error (YAML
// requires unique keys). Errors about a whole member name the key's line.
struct Member {
  YAML::Mark key_mark;
  YAML::Node value;
};
using Members = std::map<std::string, Member>;

Result<Members> members(const YAML::Node& map, const std::string& name) {
  Members out;
  for (const auto& kv : map) {
    if (!kv.first.IsScalar()) continue;  // complex keys cannot be ours
    const std::string& key = kv.first.Scalar();
    if (!out.emplace(key, Member{kv.first.Mark(), kv.second}).second)
      return Result<Members>::failure(at(kv.first.Mark()) + (name.empty() ? "" : name + ".") + printable(key) +
                                      " is given twice");
  }
  return out;
}

const YAML::Node* find(const Members& m, const std::string& key) {
  auto it = m.find(key);
  return it == m.end() ? nullptr : &it->second.value;
}

// "line N: " of the key (callers check that it is there).
std::string at_key(const Members& m, const std::string& key) { return at(m.at(key).key_mark); }

Result<double> number_of(const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) return Result<double>::failure(at(n.Mark()) + key + " is " + kind(n) + ", not a number");
  auto v = parse_number(n.Scalar());
  if (!v) return Result<double>::failure(at(n.Mark()) + key + ": " + shown(n.Scalar()) + " is not a number");
  return *v;
}

// A whole number in [1, 100000] (image sizes, matrix rows and columns).
Result<int> count_of(const YAML::Node& n, const std::string& key) {
  auto v = number_of(n, key);
  if (!v) return Result<int>::failure(v.error());
  if (!(*v >= 1 && *v <= 100000) || *v != std::floor(*v))
    return Result<int>::failure(at(n.Mark()) + key + " is not a positive integer");
  return static_cast<int>(*v);
}

// A string member (camera_name, distortion_model); absent or empty gives "".
Result<std::string> text_of(const Members& m, const std::string& key) {
  const YAML::Node* n = find(m, key);
  if (!n || n->IsNull()) return std::string();
  if (!n->IsScalar()) return Result<std::string>::failure(at(n->Mark()) + key + " is " + kind(*n) + ", not a string");
  return n->Scalar();
}

// name: {rows: R, cols: C, data: [R*C numbers]}; want_* < 0: any.
Result<cv::Mat> matrix_of(const Members& top, const std::string& name, int want_rows, int want_cols) {
  using R = Result<cv::Mat>;
  const YAML::Node* node = find(top, name);
  if (!node || !node->IsMap())
    return R::failure((node ? at_key(top, name) : std::string()) + name + " is missing or lacks rows/cols/data");
  auto m = members(*node, name);
  if (!m) return R::failure(m.error());
  const YAML::Node* rows_n = find(*m, "rows");
  const YAML::Node* cols_n = find(*m, "cols");
  const YAML::Node* data_n = find(*m, "data");
  if (!rows_n || !cols_n || !data_n) return R::failure(at_key(top, name) + name + " is missing or lacks rows/cols/data");
  auto rows = count_of(*rows_n, name + ".rows");
  if (!rows) return R::failure(rows.error());
  auto cols = count_of(*cols_n, name + ".cols");
  if (!cols) return R::failure(cols.error());
  if (!data_n->IsSequence())
    return R::failure(at(data_n->Mark()) + name + ".data is " + kind(*data_n) + ", not a [list]");
  const int r = *rows, c = *cols;
  const std::size_t n = data_n->size();
  if (static_cast<std::size_t>(r) * static_cast<std::size_t>(c) != n)
    return R::failure(at(data_n->Mark()) + name + ": " + std::to_string(n) + " values for " + std::to_string(r) + "x" +
                      std::to_string(c));
  if ((want_rows > 0 && r != want_rows) || (want_cols > 0 && c != want_cols))
    return R::failure(at_key(top, name) + name + " is " + std::to_string(r) + "x" + std::to_string(c) + ", expected " +
                      std::to_string(want_rows) + "x" + (want_cols > 0 ? std::to_string(want_cols) : "N"));
  cv::Mat out(r, c, CV_64F);
  std::size_t k = 0;
  for (const auto& item : *data_n) {
    auto x = number_of(item, name + ".data");
    if (!x) return R::failure(x.error());
    out.at<double>(static_cast<int>(k) / c, static_cast<int>(k) % c) = *x;
    ++k;
  }
  return out;
}

// yaml-cpp's own message for a syntax error, with the line; the unclosed-flow ones said
// the way the old parser did.
std::string syntax_error(const YAML::Exception& e) {
  std::string msg = e.msg;
  if (msg == YAML::ErrorMsg::END_OF_SEQ_FLOW) msg = "list not closed with ']'";
  else if (msg == YAML::ErrorMsg::END_OF_MAP_FLOW) msg = "map not closed with '}'";
  return at(e.mark) + "YAML: " + printable(msg, 200);
}

Result<RosCameraInfo> read_camera_info(const YAML::Node& root) {
  using R = Result<RosCameraInfo>;
  if (root.IsNull()) return R::failure("empty file");
  if (!root.IsMap())
    return R::failure(at(root.Mark()) + "the document is not 'key: value' lines (it is " + kind(root) + ")");
  auto top = members(root, "");
  if (!top) return R::failure(top.error());
  RosCameraInfo info;
  auto size_of = [&](const char* key) -> Result<int> {
    const YAML::Node* n = find(*top, key);
    if (!n) return Result<int>::failure(std::string(key) + " is missing (not a ROS camera_info file?)");
    return count_of(*n, key);
  };
  auto w = size_of("image_width");
  if (!w) return R::failure(w.error());
  auto h = size_of("image_height");
  if (!h) return R::failure(h.error());
  info.image_size = cv::Size(*w, *h);
  auto name = text_of(*top, "camera_name");
  if (!name) return R::failure(name.error());
  info.camera_name = *name;
  auto model = text_of(*top, "distortion_model");
  if (!model) return R::failure(model.error());
  info.distortion_model = *model;
  if (!info.distortion_model.empty() && info.distortion_model != "plumb_bob" &&
      info.distortion_model != "rational_polynomial")
    return R::failure(at_key(*top, "distortion_model") + "distortion_model " +
                      shown(info.distortion_model) + " is not supported (plumb_bob, rational_polynomial)");
  auto K = matrix_of(*top, "camera_matrix", 3, 3);
  if (!K) return R::failure(K.error());
  auto D = matrix_of(*top, "distortion_coefficients", 1, -1);
  if (!D) return R::failure(D.error());
  auto Rm = matrix_of(*top, "rectification_matrix", 3, 3);
  if (!Rm) return R::failure(Rm.error());
  auto P = matrix_of(*top, "projection_matrix", 3, 4);
  if (!P) return R::failure(P.error());
  info.K = *K;
  info.D = *D;
  info.R = *Rm;
  info.P = *P;
  const int n = info.D.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    return R::failure(at_key(*top, "distortion_coefficients") + "distortion_coefficients has " +
                      std::to_string(n) + " values (4, 5, 8, 12 or 14 expected)");
  return info;
}

}  // namespace

Result<RosCameraInfo> parse_ros_camera_info(const std::string& text) {
  using R = Result<RosCameraInfo>;
  try {
    return read_camera_info(YAML::Load(text));
  } catch (const YAML::Exception& e) {
    return R::failure(syntax_error(e));
  } catch (const std::exception& e) {  // e.g. bad_alloc inside yaml-cpp
    return R::failure(std::string("YAML: ") + e.what());
  }
}

}  // namespace palpation::tracking

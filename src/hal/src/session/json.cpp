#include <hal/session/json.h>

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <system_error>

namespace palpation::hal::json {

Value::Value(double d) {
  if (!std::isfinite(d)) return;  // JSON has no NaN: an unknown number is null
  type_ = Type::Number;
  number_ = d;
}

Value::Value(long long i) : type_(Type::Number), is_integer_(true), number_(static_cast<double>(i)), integer_(i) {}

Value::Value(unsigned long long u) : type_(Type::Number), number_(static_cast<double>(u)) {
  if (u <= static_cast<unsigned long long>(LLONG_MAX)) {
    is_integer_ = true;
    integer_ = static_cast<long long>(u);
  }
}

Value& Value::operator[](const std::string& key) {
  if (type_ == Type::Null) type_ = Type::Object;
  for (auto& m : members_)
    if (m.first == key) return m.second;
  members_.emplace_back(key, Value());
  return members_.back().second;
}

const Value* Value::find(const std::string& key) const {
  if (type_ != Type::Object) return nullptr;
  for (const auto& m : members_)
    if (m.first == key) return &m.second;
  return nullptr;
}

void Value::push_back(Value v) {
  if (type_ == Type::Null) type_ = Type::Array;
  items_.push_back(std::move(v));
}

namespace {

void dump_string(std::string& out, const std::string& s) {
  out += '"';
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  out += '"';
}

// Shortest of %.15g / %.17g that reads back to the same double. std::to_chars and
// std::from_chars: never the process locale (a German LC_NUMERIC would print "0,5").
std::string format_double(double d) {
  char buf[40];
  auto r = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::general, 15);
  double back = 0.0;
  std::from_chars(buf, r.ptr, back);
  if (back != d) r = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::general, 17);
  std::string s(buf, r.ptr);
  // Keep it a JSON number that reads back as a non-integer where it was one.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

void newline(std::string& out, int indent, int depth) {
  if (indent <= 0) return;
  out += '\n';
  out.append(static_cast<std::size_t>(indent * depth), ' ');
}

}  // namespace

void Value::dump_to(std::string& out, int indent, int depth) const {
  switch (type_) {
    case Type::Null: out += "null"; break;
    case Type::Bool: out += bool_ ? "true" : "false"; break;
    case Type::Number: out += is_integer_ ? std::to_string(integer_) : format_double(number_); break;
    case Type::String: dump_string(out, string_); break;
    case Type::Array:
      if (items_.empty()) { out += "[]"; break; }
      out += '[';
      for (std::size_t i = 0; i < items_.size(); ++i) {
        if (i) out += ',';
        newline(out, indent, depth + 1);
        items_[i].dump_to(out, indent, depth + 1);
      }
      newline(out, indent, depth);
      out += ']';
      break;
    case Type::Object:
      if (members_.empty()) { out += "{}"; break; }
      out += '{';
      for (std::size_t i = 0; i < members_.size(); ++i) {
        if (i) out += ',';
        newline(out, indent, depth + 1);
        dump_string(out, members_[i].first);
        out += indent > 0 ? ": " : ":";
        members_[i].second.dump_to(out, indent, depth + 1);
      }
      newline(out, indent, depth);
      out += '}';
      break;
  }
}

std::string Value::dump(int indent) const {
  std::string out;
  dump_to(out, indent, 0);
  if (indent > 0) out += '\n';
  return out;
}

namespace {

class Parser {
 public:
  explicit Parser(const std::string& text) : s_(text) {}

  Result<Value> document() {
    Value v;
    if (!value(v, 0)) return Result<Value>::failure(error_);
    skip_ws();
    if (pos_ != s_.size()) return fail_result("trailing characters");
    return v;
  }

 private:
  Result<Value> fail_result(const std::string& what) {
    fail(what);
    return Result<Value>::failure(error_);
  }
  bool fail(const std::string& what) {
    if (!error_.empty()) return false;
    const std::size_t at = std::min(pos_, s_.size());
    std::size_t line = 1, line_start = 0;
    for (std::size_t i = 0; i < at; ++i)
      if (s_[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    error_ = "JSON: " + what + " at line " + std::to_string(line) + ", column " + std::to_string(at - line_start + 1) +
             " (byte " + std::to_string(at) + ")";
    return false;
  }
  void skip_ws() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\n' || s_[pos_] == '\r' || s_[pos_] == '\t')) ++pos_;
  }
  bool literal(const char* word) {
    std::size_t n = std::char_traits<char>::length(word);
    if (s_.compare(pos_, n, word) != 0) return fail("invalid literal");
    pos_ += n;
    return true;
  }

  bool value(Value& out, int depth) {
    if (depth > 64) return fail("nesting too deep");
    skip_ws();
    if (pos_ >= s_.size()) return fail("unexpected end");
    char c = s_[pos_];
    if (c == '{') return object(out, depth);
    if (c == '[') return array(out, depth);
    if (c == '"') {
      std::string str;
      if (!string(str)) return false;
      out = Value(std::move(str));
      return true;
    }
    if (c == 't') { if (!literal("true")) return false; out = Value(true); return true; }
    if (c == 'f') { if (!literal("false")) return false; out = Value(false); return true; }
    if (c == 'n') { if (!literal("null")) return false; out = Value(); return true; }
    return number(out);
  }

  bool object(Value& out, int depth) {
    out = Value::object();
    ++pos_;
    skip_ws();
    if (pos_ < s_.size() && s_[pos_] == '}') { ++pos_; return true; }
    for (;;) {
      skip_ws();
      if (pos_ >= s_.size() || s_[pos_] != '"') return fail("expected a member name");
      std::string key;
      if (!string(key)) return false;
      skip_ws();
      if (pos_ >= s_.size() || s_[pos_] != ':') return fail("expected ':'");
      ++pos_;
      Value v;
      if (!value(v, depth + 1)) return false;
      out[key] = std::move(v);
      skip_ws();
      if (pos_ < s_.size() && s_[pos_] == ',') { ++pos_; continue; }
      if (pos_ < s_.size() && s_[pos_] == '}') { ++pos_; return true; }
      return fail("expected ',' or '}'");
    }
  }

  bool array(Value& out, int depth) {
    out = Value::array();
    ++pos_;
    skip_ws();
    if (pos_ < s_.size() && s_[pos_] == ']') { ++pos_; return true; }
    for (;;) {
      Value v;
      if (!value(v, depth + 1)) return false;
      out.push_back(std::move(v));
      skip_ws();
      if (pos_ < s_.size() && s_[pos_] == ',') { ++pos_; continue; }
      if (pos_ < s_.size() && s_[pos_] == ']') { ++pos_; return true; }
      return fail("expected ',' or ']'");
    }
  }

  static void append_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (cp >> 18));
      out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }

  bool hex4(unsigned& cp) {
    if (pos_ + 4 > s_.size()) return fail("short \\u escape");
    cp = 0;
    for (int i = 0; i < 4; ++i) {
      char h = s_[pos_++];
      cp <<= 4;
      if (h >= '0' && h <= '9') cp |= static_cast<unsigned>(h - '0');
      else if (h >= 'a' && h <= 'f') cp |= static_cast<unsigned>(h - 'a' + 10);
      else if (h >= 'A' && h <= 'F') cp |= static_cast<unsigned>(h - 'A' + 10);
      else return fail("bad \\u escape");
    }
    return true;
  }

  bool string(std::string& out) {
    ++pos_;  // opening quote
    while (pos_ < s_.size()) {
      char c = s_[pos_++];
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return fail("control character in string");
      if (c != '\\') { out += c; continue; }
      if (pos_ >= s_.size()) break;
      char e = s_[pos_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          unsigned cp = 0;
          if (!hex4(cp)) return false;
          if (cp >= 0xD800 && cp < 0xDC00 && s_.compare(pos_, 2, "\\u") == 0) {
            pos_ += 2;
            unsigned lo = 0;
            if (!hex4(lo)) return false;
            if (lo >= 0xDC00 && lo < 0xE000) {
              cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
            } else {  // a lone high surrogate followed by another escape: keep both as they are
              append_utf8(out, cp);
              cp = lo;
            }
          }
          append_utf8(out, cp);
          break;
        }
        default: return fail("bad escape");
      }
    }
    return fail("unterminated string");
  }

  bool number(Value& out) {
    std::size_t start = pos_;
    if (pos_ < s_.size() && s_[pos_] == '-') ++pos_;
    std::size_t digits = pos_;
    while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') ++pos_;
    if (pos_ == digits) return fail("invalid value");
    if (s_[digits] == '0' && pos_ - digits > 1) {
      pos_ = digits;
      return fail("leading zero in a number");
    }
    bool integral = true;
    if (pos_ < s_.size() && s_[pos_] == '.') {
      integral = false;
      ++pos_;
      std::size_t frac = pos_;
      while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') ++pos_;
      if (pos_ == frac) return fail("digits expected after '.'");
    }
    if (pos_ < s_.size() && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      integral = false;
      ++pos_;
      if (pos_ < s_.size() && (s_[pos_] == '+' || s_[pos_] == '-')) ++pos_;
      std::size_t exp = pos_;
      while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') ++pos_;
      if (pos_ == exp) return fail("digits expected in exponent");
    }
    const char* first = s_.data() + start;
    const char* last = s_.data() + pos_;
    if (integral) {
      long long i = 0;
      auto r = std::from_chars(first, last, i);
      if (r.ec == std::errc() && r.ptr == last) {
        out = Value(i);
        return true;
      }
    }
    double d = 0.0;
    auto r = std::from_chars(first, last, d);
    if (r.ec == std::errc::result_out_of_range) {
      if (decimal_magnitude(first, last) > 0) {
        pos_ = start;
        return fail("number out of range");
      }
      d = *first == '-' ? -0.0 : 0.0;  // underflow: as close to zero as a double gets
    } else if (r.ec != std::errc() || r.ptr != last) {
      pos_ = start;
      return fail("invalid number");
    }
    out = Value(d);
    return true;
  }

  // Roughly log10 of |number| for a grammar-checked JSON number: > 0 when it is at least 1.
  static long long decimal_magnitude(const char* p, const char* end) {
    if (p < end && *p == '-') ++p;
    long long mag = 0;
    bool seen_nonzero = false, in_fraction = false;
    for (; p < end && *p != 'e' && *p != 'E'; ++p) {
      if (*p == '.') { in_fraction = true; continue; }
      if (!seen_nonzero && *p == '0') { if (in_fraction) --mag; continue; }
      if (!seen_nonzero) seen_nonzero = true;
      if (!in_fraction) ++mag;
    }
    if (!seen_nonzero) return LLONG_MIN;
    if (p < end) {  // exponent
      ++p;
      bool negative = false;
      if (p < end && (*p == '+' || *p == '-')) negative = *p++ == '-';
      long long e = 0;
      auto r = std::from_chars(p, end, e);
      if (r.ec == std::errc::result_out_of_range) e = LLONG_MAX / 4;
      if (e > LLONG_MAX / 4) e = LLONG_MAX / 4;
      mag += negative ? -e : e;
    }
    return mag;
  }

  const std::string& s_;
  std::size_t pos_ = 0;
  std::string error_;
};

}  // namespace

Result<Value> parse(const std::string& text) { return Parser(text).document(); }

}  // namespace palpation::hal::json

#include <hal/session/json.h>

#include <cstddef>

namespace palpation::hal::json {

namespace {

// Where byte `at` of text is, 1-based.
std::string line_column(const std::string& text, std::size_t at) {
  std::size_t line = 1, line_start = 0;
  for (std::size_t i = 0; i < at && i < text.size(); ++i)
    if (text[i] == '\n') {
      ++line;
      line_start = i + 1;
    }
  return "line " + std::to_string(line) + ", column " + std::to_string(at - line_start + 1);
}

// Nesting deeper than kMaxDepth, found before parsing so no deep value is ever built: the
// byte where it starts, or npos.
std::size_t too_deep_at(const std::string& text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxDepth) return i;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return std::string::npos;
}

// nlohmann's what() without its "[json.exception.parse_error.101] parse error at " prefix,
// printable ASCII only so the message stays one line whatever the input held.
std::string one_line(const std::string& what) {
  std::string s = what;
  if (const auto close = s.find("] "); s.rfind("[json.exception.", 0) == 0 && close != std::string::npos)
    s = s.substr(close + 2);
  if (s.rfind("parse error at ", 0) == 0) s = s.substr(15);
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7F) c = '?';
  return s;
}

}  // namespace

Result<Value> parse(const std::string& text) {
  if (const std::size_t at = too_deep_at(text); at != std::string::npos)
    return Result<Value>::failure("JSON: nested deeper than " + std::to_string(kMaxDepth) + " at " +
                                  line_column(text, at));
  try {
    return Value::parse(text, nullptr, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const nlohmann::json::parse_error& e) {
    // "... at line 3, column 7: syntax error while parsing value - invalid literal; last
    // read: '...'": what went wrong, placed by the byte nlohmann stopped at.
    std::string what = one_line(e.what());
    if (const auto colon = what.find(": "); colon != std::string::npos) what = what.substr(colon + 2);
    if (const auto dash = what.find(" - "); dash != std::string::npos) what = what.substr(dash + 3);
    std::string last_read;
    if (const auto semi = what.find("; "); semi != std::string::npos) {
      last_read = what.substr(semi);
      what = what.substr(0, semi);
    }
    const std::size_t at = e.byte > 0 ? e.byte - 1 : 0;
    return Result<Value>::failure("JSON: " + what + " at " + line_column(text, at) + " (byte " + std::to_string(at) +
                                  ")" + last_read);
  } catch (const nlohmann::json::out_of_range& e) {
    return Result<Value>::failure("JSON: " + one_line(e.what()) + " (out of range of a double)");
  } catch (const nlohmann::json::exception& e) {
    return Result<Value>::failure("JSON: " + one_line(e.what()));
  }
}

std::string dump(const Value& v, int indent) {
  std::string out = v.dump(indent > 0 ? indent : -1, ' ', /*ensure_ascii=*/false, Value::error_handler_t::replace);
  if (indent > 0) out += '\n';
  return out;
}

const Value* find(const Value& v, const std::string& key) {
  if (!v.is_object()) return nullptr;
  const auto it = v.find(key);
  return it == v.end() ? nullptr : &*it;
}

}  // namespace palpation::hal::json

#pragma once
// A small JSON value with a strict parser and a pretty printer: enough for session.json
// (objects keep their insertion order so the file reads top-down as written).
// Numbers keep an exact 64-bit integer when they were written as one (seeds, serials).

#include <core/result.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace palpation::hal::json {

class Value {
 public:
  enum class Type { Null, Bool, Number, String, Array, Object };

  Value() = default;
  Value(std::nullptr_t) {}                                         // NOLINT
  Value(bool b) : type_(Type::Bool), bool_(b) {}                   // NOLINT
  Value(double d);                                                 // NOLINT; NaN/inf -> null
  Value(int i) : Value(static_cast<long long>(i)) {}               // NOLINT
  Value(long i) : Value(static_cast<long long>(i)) {}              // NOLINT
  Value(long long i);                                              // NOLINT
  Value(unsigned long long u);                                     // NOLINT
  Value(unsigned long u) : Value(static_cast<unsigned long long>(u)) {}  // NOLINT
  Value(const char* s) : type_(Type::String), string_(s) {}        // NOLINT
  Value(std::string s) : type_(Type::String), string_(std::move(s)) {}  // NOLINT

  static Value array() { Value v; v.type_ = Type::Array; return v; }
  static Value object() { Value v; v.type_ = Type::Object; return v; }

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::Null; }
  bool is_bool() const { return type_ == Type::Bool; }
  bool is_number() const { return type_ == Type::Number; }
  bool is_integer() const { return type_ == Type::Number && is_integer_; }
  bool is_string() const { return type_ == Type::String; }
  bool is_array() const { return type_ == Type::Array; }
  bool is_object() const { return type_ == Type::Object; }

  bool as_bool() const { return bool_; }
  double as_double() const { return number_; }
  long long as_int() const { return integer_; }
  const std::string& as_string() const { return string_; }

  // Object access. operator[] inserts a null member when missing (object or null only).
  Value& operator[](const std::string& key);
  const Value* find(const std::string& key) const;
  const std::vector<std::pair<std::string, Value>>& members() const { return members_; }

  // Array access.
  void push_back(Value v);
  const std::vector<Value>& items() const { return items_; }

  // Pretty-printed with `indent` spaces (0: one line).
  std::string dump(int indent = 2) const;

 private:
  void dump_to(std::string& out, int indent, int depth) const;

  Type type_ = Type::Null;
  bool bool_ = false;
  bool is_integer_ = false;
  double number_ = 0.0;
  long long integer_ = 0;
  std::string string_;
  std::vector<Value> items_;
  std::vector<std::pair<std::string, Value>> members_;
};

// Strict RFC 8259 parse of a whole document; the error names the byte offset.
Result<Value> parse(const std::string& text);

}  // namespace palpation::hal::json

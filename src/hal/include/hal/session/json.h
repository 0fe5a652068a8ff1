#pragma once
// JSON for every file the project reads or writes (session.json, summary.json, `info --json`,
// calibration reports): nlohmann-json's ordered_json (Debian nlohmann-json3-dev), so objects
// keep the order they were written in and the file reads top-down. Integers stay exact
// 64-bit integers (signed or unsigned; seeds, serials), doubles are written in their
// shortest round-trip form, both independent of the process locale.
//
// Only parse() and dump() wrap the library: errors become one-line Results (no exception
// leaves here) and text that is not valid UTF-8 is written with U+FFFD instead of throwing.

#include <core/result.h>

#include <nlohmann/json.hpp>

#include <string>

namespace palpation::hal::json {

using Value = nlohmann::ordered_json;

inline constexpr int kMaxDepth = 64;  // nesting a session file never needs; bounds the recursion

// Strict RFC 8259 parse of a whole document (no comments, no trailing commas, numbers in the
// range of a double). Errors are one line starting "JSON: " and name the line and column.
Result<Value> parse(const std::string& text);

// Pretty-printed with `indent` spaces and a final newline; indent 0: one line, no newline.
std::string dump(const Value& v, int indent = 2);

// The member `key` of an object, or nullptr (missing, or v is not an object).
const Value* find(const Value& v, const std::string& key);

}  // namespace palpation::hal::json

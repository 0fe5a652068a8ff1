#pragma once
// The CSV vocabulary every reader shares (force.csv, frames.csv, palpation LOG.csv,
// track.csv, truth_*.csv, imported force files): our files are plain comma-separated
// fields without quoting, one record a line. Numbers in fields: core/numbers.h.
// Readers' errors name the file, the line and the column ("force.csv line 7: bad fx_n 'abc'"),
// with the field shown through quote().

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace palpation::csv {

// Without blanks (spaces, tabs, a CR) at either end.
inline std::string_view trim(std::string_view s) {
  auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

// The fields of one line, split at every ',' ("a,,b," is 4 fields, the last empty); a line's
// trailing CR (a file written on Windows) is not part of its last field. `trim_fields` also
// strips blanks around each field (hand-edited logs). The views point into `line`.
inline std::vector<std::string_view> split(std::string_view line, bool trim_fields = false) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  std::vector<std::string_view> out;
  for (;;) {
    const std::size_t comma = line.find(',');
    const std::string_view field = line.substr(0, comma);
    out.push_back(trim_fields ? trim(field) : field);
    if (comma == std::string_view::npos) return out;
    line.remove_prefix(comma + 1);
  }
}

// A field as shown in an error: quoted, at most 32 bytes, printable ASCII only (others '?'),
// so a message stays one readable line whatever the file holds.
inline std::string quote(std::string_view field) {
  std::string out = "'";
  for (std::size_t i = 0; i < field.size() && i < 32; ++i) {
    const auto c = static_cast<unsigned char>(field[i]);
    out += (c >= 0x20 && c < 0x7F) ? static_cast<char>(c) : '?';
  }
  if (field.size() > 32) out += "...";
  return out + "'";
}

// A UTF-8 byte-order mark at the start of a header line (spreadsheet exports) removed.
inline std::string_view without_bom(std::string_view header) {
  if (header.size() >= 3 && header.compare(0, 3, "\xEF\xBB\xBF") == 0) header.remove_prefix(3);
  return header;
}

}  // namespace palpation::csv

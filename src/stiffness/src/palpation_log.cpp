#include "stiffness/palpation_log.h"

#include <core/csv.h>
#include <core/numbers.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <locale>
#include <map>
#include <numeric>
#include <sstream>

namespace palpation::stiffness {
namespace {

using numbers::finite_point;

// Not a number is data here (a lost FBG peak, a lost track), so it is kept as NaN.
double parse_number(std::string_view s) {
  double v = 0.0;
  return numbers::parse_double(s, v) ? v : std::nan("");
}

// Linear interpolation of a position track over rows where it is missing, bridging gaps of
// at most max_gap_s; returns false for rows left without a position.
template <typename P>
std::vector<bool> bridge_gaps(const std::vector<double>& t, std::vector<P>& p, double max_gap_s, std::size_t& bridged) {
  const std::size_t n = t.size();
  std::vector<bool> ok(n, false);
  std::size_t prev = n;  // last valid index
  for (std::size_t i = 0; i < n; ++i) {
    if (!finite_point(p[i])) continue;
    ok[i] = true;
    if (prev != n && i > prev + 1 && t[i] - t[prev] <= max_gap_s) {
      for (std::size_t j = prev + 1; j < i; ++j) {
        const double a = (t[j] - t[prev]) / (t[i] - t[prev]);
        p[j] = p[prev] + (p[i] - p[prev]) * a;
        ok[j] = true;
        ++bridged;
      }
    }
    prev = i;
  }
  return ok;
}

}  // namespace

Result<PreparedLog> prepare_log(const PalpationLog& raw, const LogPreparationOptions& options) {
  const std::size_t n = raw.time_s.size();
  if (raw.force_n.size() != n || raw.tool_mm.size() != n || raw.image_px.size() != n)
    return Result<PreparedLog>::failure("log columns have different lengths");
  if (n == 0) return Result<PreparedLog>::failure("log is empty: no samples");
  PreparedLog out;

  std::vector<std::size_t> idx;
  idx.reserve(n);
  std::size_t bad_time = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(raw.time_s[i])) idx.push_back(i);
    else ++bad_time;
  }
  if (bad_time) out.warnings.push_back(std::to_string(bad_time) + " rows with a non-finite time_s dropped");
  if (!std::is_sorted(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return raw.time_s[a] < raw.time_s[b]; })) {
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return raw.time_s[a] < raw.time_s[b]; });
    out.warnings.push_back("time_s not in increasing order: rows sorted by time");
  }
  std::vector<std::size_t> uniq;
  uniq.reserve(idx.size());
  std::size_t dup = 0;
  for (std::size_t k = 0; k < idx.size(); ++k) {
    if (!uniq.empty() && raw.time_s[idx[k]] == raw.time_s[uniq.back()]) { ++dup; continue; }
    uniq.push_back(idx[k]);
  }
  if (dup) out.warnings.push_back(std::to_string(dup) + " rows with a duplicate time_s dropped (first kept)");

  PalpationLog sorted;
  std::size_t bad_force = 0;
  for (std::size_t i : uniq) {
    if (!std::isfinite(raw.force_n[i])) { ++bad_force; continue; }
    sorted.time_s.push_back(raw.time_s[i]);
    sorted.force_n.push_back(raw.force_n[i]);
    sorted.tool_mm.push_back(raw.tool_mm[i]);
    sorted.image_px.push_back(raw.image_px[i]);
  }
  if (bad_force) out.warnings.push_back(std::to_string(bad_force) + " rows with a non-finite force_N dropped");
  if (sorted.size() == 0) return Result<PreparedLog>::failure("no sample with a finite force_N in the log");

  std::size_t bridged = 0;
  auto ok3 = bridge_gaps(sorted.time_s, sorted.tool_mm, options.max_position_gap_s, bridged);
  std::size_t bridged_px = 0;
  auto ok2 = bridge_gaps(sorted.time_s, sorted.image_px, options.max_position_gap_s, bridged_px);
  if (bridged || bridged_px)
    out.warnings.push_back(std::to_string(std::max(bridged, bridged_px)) + " rows with a missing tool position interpolated from neighbours");
  std::size_t no_pos = 0;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    if (!ok3[i] || !ok2[i]) { ++no_pos; continue; }
    out.log.time_s.push_back(sorted.time_s[i]);
    out.log.force_n.push_back(sorted.force_n[i]);
    out.log.tool_mm.push_back(sorted.tool_mm[i]);
    out.log.image_px.push_back(sorted.image_px[i]);
  }
  if (no_pos) out.warnings.push_back(std::to_string(no_pos) + " rows without a usable tool position dropped");
  if (out.log.size() < options.min_samples)
    return Result<PreparedLog>::failure("only " + std::to_string(out.log.size()) +
                                        " usable samples in the log (need at least " +
                                        std::to_string(options.min_samples) + ")");
  return out;
}

Result<PalpationLog> read_palpation_log_csv(std::istream& in, const std::string& name) {
  static const char* kColumns[] = {"time_s", "force_N", "tool_x_mm", "tool_y_mm", "tool_z_mm", "u_px", "v_px"};
  std::string line;
  if (!std::getline(in, line)) return Result<PalpationLog>::failure(name + ": empty file, no header");
  const auto header = csv::split(csv::without_bom(line), /*trim_fields=*/true);
  std::map<std::string, std::size_t, std::less<>> col;
  for (std::size_t i = 0; i < header.size(); ++i) col[std::string(header[i])] = i;
  std::size_t at[7];
  for (int c = 0; c < 7; ++c) {
    auto it = col.find(kColumns[c]);
    if (it == col.end()) return Result<PalpationLog>::failure(name + ": missing column " + kColumns[c]);
    at[c] = it->second;
  }
  const std::size_t needed = *std::max_element(at, at + 7) + 1;
  PalpationLog log;
  std::size_t row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (csv::trim(line).empty()) continue;
    const auto f = csv::split(line, /*trim_fields=*/true);
    if (f.size() < needed)
      return Result<PalpationLog>::failure(name + ": line " + std::to_string(row) + " has " + std::to_string(f.size()) +
                                           " fields, the header needs " + std::to_string(needed));
    double v[7];
    for (int c = 0; c < 7; ++c) v[c] = parse_number(f[at[c]]);
    log.time_s.push_back(v[0]);
    log.force_n.push_back(v[1]);
    log.tool_mm.emplace_back(v[2], v[3], v[4]);
    log.image_px.emplace_back(v[5], v[6]);
  }
  if (log.size() == 0) return Result<PalpationLog>::failure(name + ": header only, no samples");
  return log;
}

Result<PalpationLog> read_palpation_log_csv_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Result<PalpationLog>::failure(path + ": cannot open");
  return read_palpation_log_csv(in, path);
}

void write_palpation_log_csv(std::ostream& out, const PalpationLog& log) {
  out << kPalpationLogCsvHeader << "\n";
  write_palpation_log_rows(out, log);
}

void write_palpation_log_rows(std::ostream& out, const PalpationLog& log) {
  const std::locale previous = out.imbue(std::locale::classic());  // '.' whatever the user's locale
  const auto precision = out.precision(17);  // round-trips every double
  for (std::size_t i = 0; i < log.size(); ++i) {
    out << log.time_s[i] << ',' << log.force_n[i] << ',' << log.tool_mm[i].x << ',' << log.tool_mm[i].y << ','
        << log.tool_mm[i].z << ',' << log.image_px[i].x << ',' << log.image_px[i].y << '\n';
  }
  out.precision(precision);
  out.imbue(previous);
}

}  // namespace palpation::stiffness

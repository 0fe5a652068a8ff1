#pragma once
// A small option parser shared by every `palpation` subcommand, so they all accept the same
// shapes (--name VALUE, --name=VALUE, --flag) and fail the same way: one line naming the
// offending option, non-zero exit.

#include <core/result.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace palpation::pipeline {

struct OptionSpec {
  std::string name;         // without dashes: "seed"
  std::string value_name;   // "N"; empty for a flag
  std::string help;
  bool required = false;
};

class Args {
 public:
  // Parses argv (after the subcommand name). Unknown options, missing values and missing
  // required options are errors. `--help` sets help_requested() and skips the checks.
  static Result<Args> parse(const std::vector<std::string>& argv, const std::vector<OptionSpec>& specs);

  bool help_requested() const { return help_; }
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  bool flag(const std::string& name) const { return has(name); }
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  // Typed getters: an unparsable or out-of-range value is an error naming the option.
  Result<double> get_double(const std::string& name, double fallback, double min, double max) const;
  Result<long long> get_int(const std::string& name, long long fallback, long long min, long long max) const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::map<std::string, std::string> values_;
  std::vector<std::string> positional_;
  bool help_ = false;
};

// "usage: palpation NAME OPTIONS\n\nsummary\n\noptions:\n  --x N  help..."
std::string usage(const std::string& command, const std::string& synopsis, const std::string& summary,
                  const std::vector<OptionSpec>& specs);

}  // namespace palpation::pipeline

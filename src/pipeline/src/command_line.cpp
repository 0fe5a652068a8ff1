#include <pipeline/command_line.h>

#include <core/numbers.h>

#include <locale>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace palpation::pipeline {

Result<Args> Args::parse(const std::vector<std::string>& argv, const std::vector<OptionSpec>& specs) {
  Args args;
  auto find = [&](const std::string& name) -> const OptionSpec* {
    for (const auto& s : specs)
      if (s.name == name) return &s;
    return nullptr;
  };
  for (std::size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "--help" || a == "-h") {
      args.help_ = true;
      continue;
    }
    if (a.rfind("--", 0) != 0 || a.size() == 2) {
      args.positional_.push_back(a);
      continue;
    }
    std::string name = a.substr(2);
    std::optional<std::string> inline_value;
    if (auto eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const OptionSpec* spec = find(name);
    if (!spec) return Result<Args>::failure("unknown option --" + name);
    if (spec->value_name.empty()) {
      if (inline_value) return Result<Args>::failure("option --" + name + " takes no value");
      args.values_[name] = "";
      continue;
    }
    if (inline_value) {
      args.values_[name] = *inline_value;
    } else {
      if (i + 1 >= argv.size()) return Result<Args>::failure("option --" + name + " needs a value (" + spec->value_name + ")");
      args.values_[name] = argv[++i];
    }
  }
  if (!args.help_) {
    for (const auto& s : specs)
      if (s.required && !args.has(s.name)) return Result<Args>::failure("missing required option --" + s.name);
  }
  return args;
}

std::optional<std::string> Args::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::string Args::get_or(const std::string& name, const std::string& fallback) const {
  auto v = get(name);
  return v ? *v : fallback;
}

Result<double> Args::get_double(const std::string& name, double fallback, double min, double max) const {
  auto v = get(name);
  if (!v) return fallback;
  double d = 0.0;
  if (!numbers::parse_double(*v, d)) return Result<double>::failure("--" + name + ": '" + *v + "' is not a number");
  if (d < min || d > max) {
    auto bound = [](double b) { return std::isfinite(b) ? numbers::format_round_trip(b) : (b < 0 ? "-inf" : "inf"); };
    return Result<double>::failure("--" + name + ": " + *v + " is out of range [" + bound(min) + ", " + bound(max) + "]");
  }
  return d;
}

Result<long long> Args::get_int(const std::string& name, long long fallback, long long min, long long max) const {
  auto v = get(name);
  if (!v) return fallback;
  std::int64_t n = 0;
  if (!numbers::parse_int64(*v, n)) return Result<long long>::failure("--" + name + ": '" + *v + "' is not an integer");
  if (n < min || n > max)
    return Result<long long>::failure("--" + name + ": " + *v + " is out of range [" + std::to_string(min) + ", " +
                                      std::to_string(max) + "]");
  return static_cast<long long>(n);
}

std::string usage(const std::string& command, const std::string& synopsis, const std::string& summary,
                  const std::vector<OptionSpec>& specs) {
  std::ostringstream os;
  os.imbue(std::locale::classic());
  // Subcommands print as "palpation NAME"; a whole program (palpation-workstation) as itself.
  const std::string program = command.rfind("palpation", 0) == 0 ? command : "palpation " + command;
  os << "usage: " << program << " " << synopsis << "\n\n" << summary << "\n\noptions:\n";
  for (const auto& s : specs) {
    std::string left = "  --" + s.name + (s.value_name.empty() ? "" : " " + s.value_name);
    os << left;
    if (left.size() < 28) os << std::string(28 - left.size(), ' ');
    else os << "\n" << std::string(28, ' ');
    os << s.help << (s.required ? " (required)" : "") << "\n";
  }
  os << "  --help                    show this help\n";
  return os.str();
}

}  // namespace palpation::pipeline

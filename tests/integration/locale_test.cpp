// Numbers in files never follow the user's locale (issue 12): the CLI's commands, run
// in-process under a decimal-comma locale, write byte for byte what they write under "C".
// The comma locale is both the C library's (de_DE.UTF-8 or fr_FR.UTF-8 when installed; the
// workstation's Qt adopts it with setlocale(LC_ALL, "")) and the C++ global locale (a numpunct
// with ',' and '.' grouping, set in any case, so the test bites where no locale is installed).
#include "cli/commands.h"
#include "file_text.h"
#include "cli/qt_app.h"

#include <gtest/gtest.h>

#include <clocale>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <locale>
#include <map>
#include <sstream>
#include <unistd.h>

namespace palpation {
namespace {

namespace fs = std::filesystem;

using palpation::test::slurp;

// What a German C++ locale does to numbers: 1234.5 -> "1.234,5".
struct CommaNumpunct : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

// Sets the decimal-comma locales for its lifetime; says which C library locale it found.
class CommaLocale {
 public:
  CommaLocale() : c_before_(std::setlocale(LC_ALL, nullptr)), cpp_before_(std::locale()) {
    for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8", "fr_FR.utf8"})
      if (std::setlocale(LC_ALL, name)) {
        c_locale_ = name;
        break;
      }
    std::locale::global(std::locale(std::locale::classic(), new CommaNumpunct));
  }
  ~CommaLocale() {
    std::locale::global(cpp_before_);
    std::setlocale(LC_ALL, c_before_.c_str());
  }
  const std::string& c_locale() const { return c_locale_; }

 private:
  std::string c_before_;
  std::locale cpp_before_;
  std::string c_locale_;
};

struct RunOutput {
  std::map<std::string, std::string> files;  // relative path -> bytes
  std::map<std::string, std::string> stdout_of;
};

// The files a researcher's scripts read, written by simulate, info, analyze (session and
// log), replay (the live pipeline) and export.
RunOutput run_everything(const fs::path& root) {
  RunOutput r;
  fs::remove_all(root);
  fs::create_directories(root);
  auto cmd = [&](const std::string& name, const cli::CommandArgs& args) {
    std::ostringstream out, err;
    const int rc = cli::run_main(args, out, err);
    EXPECT_EQ(rc, 0) << name << ": " << err.str();
    r.stdout_of[name] = out.str();
  };
  const std::string sim = (root / "sim").string();
  cmd("simulate", {"simulate", "--scenario", "phantom", "--tumor", "oval", "--seed", "1", "--seconds", "4", "--out", sim});
  cmd("info", {"info", sim, "--json"});
  cmd("analyze_session", {"analyze", "--session", sim, "--target-force", "7.5", "--out", (root / "an").string()});
  cmd("replay", {"replay", sim, "--fast", "--click", "248.2761,220.3791@0", "--target-force", "7.5", "--quiet", "--out",
                 (root / "rep").string()});
  cmd("analyze_log", {"analyze", "--log", (root / "rep" / "palpation_log.csv").string(), "--target-force", "7.5",
                      "--out", (root / "an_log").string()});
  cmd("export", {"export", sim, "--from", "1.5", "--to", "2.5", "--out", (root / "cut").string()});
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = e.path().extension().string();
    if (ext != ".csv" && ext != ".json" && ext != ".yaml" && ext != ".png") continue;
    std::string text = slurp(e.path());
    // The wall-clock creation time is the one field that differs between two runs.
    if (e.path().filename() == "session.json" || e.path().filename() == "summary.json") {
      const auto at = text.find("\"created_utc\"");
      if (at != std::string::npos) text.erase(at, text.find('\n', at) - at);
    }
    r.files[fs::relative(e.path(), root).string()] = std::move(text);
  }
  return r;
}

TEST(LocaleIndependence, CliFilesAreByteIdenticalUnderADecimalCommaLocale) {
  auto app = cli::core_app_if_none();  // made now, so its setlocale() cannot undo the test's
  const fs::path root = fs::temp_directory_path() / ("palpation_locale_" + std::to_string(::getpid()));
  const RunOutput c = run_everything(root / "c");
  RunOutput comma;
  std::string which;
  {
    CommaLocale locale;
    which = locale.c_locale().empty() ? "none installed" : locale.c_locale();
    // The locale is really in force: the C library and C++ streams print a comma.
    char probe[16];
    std::snprintf(probe, sizeof probe, "%.1f", 0.5);
    std::ostringstream cpp;
    cpp << 1234.5;
    EXPECT_EQ(cpp.str(), "1.234,5");
    if (!locale.c_locale().empty()) {
      EXPECT_STREQ(probe, "0,5");
    }
    comma = run_everything(root / "comma");
  }
  std::printf("decimal-comma C library locale: %s; C++ global locale: ',' with '.' grouping\n", which.c_str());
  ASSERT_GT(c.files.size(), 15u);
  for (const char* must : {"sim/session.json", "sim/frames.csv", "sim/force.csv", "an/points.csv", "an/summary.json",
                           "rep/track.csv", "rep/points.csv", "rep/summary.json", "rep/palpation_log.csv",
                           "an_log/points.csv", "cut/force.csv"})
    EXPECT_TRUE(c.files.count(must)) << must << " not written";
  for (const auto& [path, bytes] : c.files) {
    auto it = comma.files.find(path);
    ASSERT_NE(it, comma.files.end()) << path << " not written under the comma locale";
    EXPECT_TRUE(it->second == bytes) << path << " differs under the comma locale";
  }
  EXPECT_EQ(comma.files.size(), c.files.size());
  for (const char* name : {"info", "analyze_session", "analyze_log"}) {
    std::string a = c.stdout_of.at(name), b = comma.stdout_of.at(name);
    // Output paths differ by the run's folder name only.
    for (std::string* s : {&a, &b})
      for (const std::string& dir : {(root / "comma").string(), (root / "c").string()})
        for (std::size_t at; (at = s->find(dir)) != std::string::npos;) s->replace(at, dir.size(), "ROOT");
    for (std::string* s : {&a, &b}) {
      const auto at = s->find("\"created_utc\"");
      if (at != std::string::npos) s->erase(at, s->find('\n', at) - at);
    }
    EXPECT_EQ(a, b) << name << " prints differently under the comma locale";
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace palpation

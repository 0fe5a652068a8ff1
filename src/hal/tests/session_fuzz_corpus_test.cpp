// Every file of the fuzz seed corpora (tests/fuzz/corpus/) through the fuzz entry functions,
// in the normal g++ build: the corpus (including inputs the fuzzers found) is a regression
// test without clang/libFuzzer.
#include "../../../tests/fuzz/fuzz_entries.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::vector<fs::path> corpus(const char* name) {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(PALPATION_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / name;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file()) files.push_back(it->path());
  std::sort(files.begin(), files.end());
  return files;
}

template <typename Entry>
void run_corpus(const char* name, Entry entry) {
  const auto files = corpus(name);
  ASSERT_GE(files.size(), 5u) << "corpus " << name << " missing";
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), "") << f.filename();
  }
}

}  // namespace

TEST(SessionFuzzCorpus, SessionJson) { run_corpus("session_json", palpation::fuzz::session_json_one_input); }

TEST(SessionFuzzCorpus, ForceCsv) { run_corpus("force_csv", palpation::fuzz::force_csv_one_input); }

TEST(SessionFuzzCorpus, EmptyInputs) {
  EXPECT_EQ(palpation::fuzz::session_json_one_input(nullptr, 0), "");
  EXPECT_EQ(palpation::fuzz::force_csv_one_input(nullptr, 0), "");
}

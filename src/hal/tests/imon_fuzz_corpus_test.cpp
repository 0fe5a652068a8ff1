// Every file of tests/fuzz/corpus/imon/ through the imon fuzz entry, in the normal build.
#include "../../../tests/fuzz/fuzz_imon_entry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace fs = std::filesystem;

TEST(ImonFuzzCorpus, EveryCorpusFile) {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(PALPATION_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / "imon";
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file()) files.push_back(it->path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 5u) << "corpus imon missing";
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(palpation::fuzz::imon_one_input(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), "")
        << f.filename();
  }
  EXPECT_EQ(palpation::fuzz::imon_one_input(nullptr, 0), "");
}

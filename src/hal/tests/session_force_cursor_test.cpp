// ForceCursor: force.csv read from disk block by block (the reader keeps only an index), so
// replaying or exporting a long session does not hold its force table in memory.

#include "session_test_util.h"

#include <hal/session/session_reader.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

namespace palpation::hal::session {
namespace {

namespace fs = std::filesystem;
using namespace testing;

constexpr double kInf = std::numeric_limits<double>::infinity();

// 12 pairs and `samples` force samples at 1 kHz (most of them after the last pair).
std::string write_session(const std::string& name, std::uint64_t samples) {
  const std::string dir = scratch_dir(name);
  auto w = SessionWriter::create(dir, small_options());
  EXPECT_TRUE(w.ok()) << w.error();
  std::uint64_t serial = 0;
  for (int k = 0; k < 12; ++k) {
    std::vector<ForceSample> chunk;
    StereoPair p = synthetic_pair(k);
    while (static_cast<double>(serial) / 1000.0 <= p.time_s()) chunk.push_back(synthetic_force(serial++));
    p.force = chunk.back();
    EXPECT_TRUE((*w)->write_force(chunk).ok());
    EXPECT_TRUE((*w)->write_pair(p).ok());
  }
  std::vector<ForceSample> rest;
  while (serial < samples) rest.push_back(synthetic_force(serial++));
  EXPECT_TRUE((*w)->write_force(rest).ok());
  EXPECT_TRUE((*w)->close().ok());
  return dir;
}

std::shared_ptr<const SessionReader> open_ok(const std::string& dir) {
  auto r = SessionReader::open(dir);
  EXPECT_TRUE(r.ok()) << r.error();
  return r ? *r : nullptr;
}

TEST(ForceCursor, IndexesBlocksAndReadsEverySampleOnce) {
  auto s = open_ok(write_session("blocks", 10000));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->force_count(), 10000);
  ASSERT_EQ(s->force_blocks().size(), 3u);  // 4096 + 4096 + 1808
  EXPECT_EQ(s->force_blocks()[1].first_row, kForceBlockRows);
  EXPECT_EQ(s->force_blocks()[2].rows, 10000 - 2 * kForceBlockRows);
  EXPECT_EQ(s->force_blocks()[1].first_serial, 4096u);
  EXPECT_TRUE(s->force_serials_increasing());
  auto all = s->load_force();
  ASSERT_TRUE(all.ok()) << all.error();
  ASSERT_EQ(all->size(), 10000u);
  for (std::uint64_t i = 0; i < 10000; ++i) {
    const ForceSample want = synthetic_force(i);
    const ForceSample& got = (*all)[i];
    ASSERT_EQ(got.serial, i);
    ASSERT_EQ(got.time_s, want.time_s);
    ASSERT_EQ(got.force_valid, want.force_valid);
    if (want.force_valid) ASSERT_EQ(got.f_n, want.f_n);
    else ASSERT_TRUE(std::isnan(got.f_n));
  }
  // The summary comes from the index, not from a loaded table.
  EXPECT_NEAR(s->summary().measured_force_rate_hz, 1000.0, 1e-6);
}

TEST(ForceCursor, SeeksAndReadsAcrossBlockBoundaries) {
  auto s = open_ok(write_session("seek", 10000));
  ASSERT_TRUE(s);
  ForceCursor c(s);
  // Next after 4.090 s is serial 4091, in block 0; up to 4.100 s crosses into block 1.
  ASSERT_TRUE(c.seek_after(4.0905).ok());
  std::vector<ForceSample> out;
  ASSERT_TRUE(c.read_until(4.1, out).ok());
  ASSERT_EQ(out.size(), 10u);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].serial, 4091 + i);
  // Continues where it stopped; a bounded read returns at most max_samples.
  out.clear();
  ASSERT_TRUE(c.read_until(kInf, out, 5).ok());
  ASSERT_EQ(out.size(), 5u);
  EXPECT_EQ(out.front().serial, 4101u);
  // Seeking backwards, to the start and past the end.
  ASSERT_TRUE(c.seek_after(-kInf).ok());
  out.clear();
  ASSERT_TRUE(c.read_until(0.0025, out).ok());
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out.front().serial, 0u);
  ASSERT_TRUE(c.seek_after(9.999).ok());
  EXPECT_TRUE(c.at_end());
  out.clear();
  ASSERT_TRUE(c.read_until(kInf, out).ok());
  EXPECT_TRUE(out.empty());
  // A time between two samples exactly on a block's last sample.
  ASSERT_TRUE(c.seek_after(4.095).ok());  // serial 4095 is block 0's last
  out.clear();
  ASSERT_TRUE(c.read_until(4.096, out).ok());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out.front().serial, 4096u);
}

TEST(ForceCursor, FindsSamplesBySerialInAnyBlock) {
  auto s = open_ok(write_session("serial", 10000));
  ASSERT_TRUE(s);
  ForceCursor c(s);
  for (std::uint64_t serial : {0u, 4095u, 4096u, 9000u, 9999u, 17u}) {
    auto f = c.with_serial(serial);
    ASSERT_TRUE(f.ok()) << f.error();
    ASSERT_TRUE(f->has_value()) << serial;
    EXPECT_EQ((*f)->serial, serial);
    EXPECT_EQ((*f)->time_s, synthetic_force(serial).time_s);
  }
  auto none = c.with_serial(10000);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
}

TEST(ForceCursor, AFileChangedAfterOpeningIsAnErrorNotACrash) {
  const std::string dir = write_session("changed", 9000);
  auto s = open_ok(dir);
  ASSERT_TRUE(s);
  fs::resize_file(fs::path(dir) / kForceCsv, fs::file_size(fs::path(dir) / kForceCsv) / 2);
  ForceCursor c(s);
  std::vector<ForceSample> out;
  Status st = c.read_until(kInf, out);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().find("force.csv"), std::string::npos) << st.error();
  EXPECT_TRUE(c.at_end());
  EXPECT_FALSE(s->load_force().ok());
}

}  // namespace
}  // namespace palpation::hal::session

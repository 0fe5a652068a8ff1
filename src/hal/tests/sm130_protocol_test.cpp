// The sm130 framing and #GET_DATA decoder: pure functions over bytes.
#include <hal/sm130_protocol.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

using namespace palpation::hal::sm130;

namespace {

Header sample_header(std::uint32_t serial) {
  Header h;
  h.peaks_per_channel = {1, 1, 1, 1};
  h.serial = serial;
  h.timestamp_s = 1234;
  h.timestamp_us = 567'000;
  h.granularity = 1'000'000;
  h.start_wavelength_raw = 1510u * 1'000'000u;
  h.end_wavelength_raw = 1590u * 1'000'000u;
  h.buffer_percent = 7;
  h.header_version = 1;
  return h;
}

std::vector<std::uint32_t> peaks(double a, double b, double c, double d) {
  std::vector<std::uint32_t> p;
  for (double w : {a, b, c, d}) p.push_back(static_cast<std::uint32_t>(std::llround(w * 1e6)));
  return p;
}

std::vector<std::uint8_t> good_payload(std::uint32_t serial) {
  return encode_data(sample_header(serial), peaks(1535.1, 1540.2, 1545.3, 1550.4));
}

}  // namespace

TEST(Sm130Protocol, DecodesHeaderFieldsAndWavelengths) {
  const auto p = good_payload(42);
  ASSERT_EQ(p.size(), kHeaderBytes + 16);
  const Decoded d = decode_data(p.data(), p.size(), DecodeOptions{});
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_EQ(d.reply.header.serial, 42u);
  EXPECT_EQ(d.reply.header.peak_count, 4u);
  EXPECT_EQ(d.reply.header.timestamp_s, 1234u);
  EXPECT_EQ(d.reply.header.timestamp_us, 567'000u);
  EXPECT_NEAR(d.reply.header.timestamp_s_total(), 1234.567, 1e-9);
  EXPECT_EQ(d.reply.header.buffer_percent, 7);
  EXPECT_EQ(d.reply.header.header_version, 1);
  EXPECT_EQ(d.reply.header.header_length, 88);
  EXPECT_NEAR(d.reply.wavelength_nm[0], 1535.1, 1e-6);
  EXPECT_NEAR(d.reply.wavelength_nm[3], 1550.4, 1e-6);
  EXPECT_FALSE(d.reply.at_window_edge);
}

TEST(Sm130Protocol, ByteLayoutIsLittleEndianDwords) {
  // Hand-built header: DWORD 3 = 4 peaks, DWORD 4 = ch1 1 | ch2 1 << 16, DWORD 7 serial 0x01020304.
  std::vector<std::uint8_t> p(kHeaderBytes + 16, 0);
  p[12] = 4;
  p[16] = 1; p[18] = 1; p[20] = 1; p[22] = 1;
  p[28] = 0x04; p[29] = 0x03; p[30] = 0x02; p[31] = 0x01;
  p[48 + 2] = 88;                                 // header length in DWORD 12 bytes 2-3
  p[72] = 0x10; p[73] = 0x27;                     // granularity 10000
  for (int i = 0; i < 4; ++i) {                   // 1540.0000 nm = 15'400'000
    const std::uint32_t v = 15'400'000u + static_cast<std::uint32_t>(i);
    std::memcpy(&p[kHeaderBytes + 4 * static_cast<std::size_t>(i)], &v, 4);  // (the test host is little-endian)
  }
  const Decoded d = decode_data(p.data(), p.size(), DecodeOptions{});
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_EQ(d.reply.header.serial, 0x01020304u);
  EXPECT_EQ(d.reply.header.granularity, 10000u);
  EXPECT_NEAR(d.reply.wavelength_nm[2], 1540.0002, 1e-9);
}

TEST(Sm130Protocol, RefusesBadRepliesWithTheReason) {
  DecodeOptions o;
  auto p = good_payload(1);
  EXPECT_EQ(decode_data(p.data(), 60, o).refusal, Refusal::Truncated);
  EXPECT_EQ(decode_data(p.data(), p.size() - 1, o).refusal, Refusal::Truncated);
  EXPECT_EQ(decode_data(nullptr, 0, o).refusal, Refusal::Truncated);

  auto h = sample_header(1);
  h.peaks_per_channel = {2, 1, 1, 0};
  p = encode_data(h, peaks(1535, 1536, 1540, 1545));
  const Decoded wrong = decode_data(p.data(), p.size(), o);
  EXPECT_EQ(wrong.refusal, Refusal::WrongChannelCount);
  EXPECT_NE(wrong.message.find("2,1,1,0"), std::string::npos) << wrong.message;

  h = sample_header(1);
  auto raw = peaks(1535, 1540, 1545, 1550);
  raw[2] = 0xffffffffu;  // 4295 nm
  p = encode_data(h, raw);
  EXPECT_EQ(decode_data(p.data(), p.size(), o).refusal, Refusal::BadWavelength);
  raw[2] = 0;  // a lost peak reported as 0
  p = encode_data(h, raw);
  EXPECT_EQ(decode_data(p.data(), p.size(), o).refusal, Refusal::BadWavelength);

  h.granularity = 0;
  p = encode_data(h, peaks(1535, 1540, 1545, 1550));
  EXPECT_NE(decode_data(p.data(), p.size(), o).refusal, Refusal::None);

  h = sample_header(1);
  h.error_code = 3;
  p = encode_data(h, peaks(1535, 1540, 1545, 1550));
  EXPECT_EQ(decode_data(p.data(), p.size(), o).refusal, Refusal::DeviceError);

  std::vector<std::uint8_t> big(o.max_payload_bytes + 1, 0);
  EXPECT_EQ(decode_data(big.data(), big.size(), o).refusal, Refusal::Oversized);

  // Peak count disagreeing with the per-channel counts.
  p = good_payload(1);
  p[12] = 9;
  EXPECT_NE(decode_data(p.data(), p.size(), o).refusal, Refusal::None);
}

TEST(Sm130Protocol, FlagsAPeakAtTheScanWindowEdge) {
  auto h = sample_header(1);
  const auto p = encode_data(h, peaks(1510.0, 1540, 1545, 1550));
  const Decoded d = decode_data(p.data(), p.size(), DecodeOptions{});
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_TRUE(d.reply.at_window_edge);
}

TEST(Sm130Protocol, OtherChannelLayouts) {
  DecodeOptions o;
  o.expected_peaks_per_channel = {4, 0, 0, 0};  // four gratings on one fibre
  auto h = sample_header(3);
  h.peaks_per_channel = {4, 0, 0, 0};
  const auto p = encode_data(h, peaks(1535, 1540, 1545, 1550));
  const Decoded d = decode_data(p.data(), p.size(), o);
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_NEAR(d.reply.wavelength_nm[1], 1540.0, 1e-9);
}

TEST(Sm130Protocol, FramingFindsRepliesAcrossArbitrarySplits) {
  std::vector<std::uint8_t> stream;
  for (std::uint32_t s = 0; s < 20; ++s) {
    const auto f = frame(good_payload(s));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  EXPECT_EQ(length_prefix(104), "0000000104");
  std::mt19937 rng(7);
  FrameReader r(1024);
  std::vector<std::uint8_t> payload;
  std::uint32_t expect = 0;
  for (std::size_t pos = 0; pos < stream.size();) {
    const std::size_t n = std::min<std::size_t>(stream.size() - pos, 1 + rng() % 150);
    r.append(stream.data() + pos, n);
    pos += n;
    while (r.next(payload)) {
      const Decoded d = decode_data(payload.data(), payload.size(), DecodeOptions{});
      ASSERT_TRUE(d.ok()) << d.message;
      EXPECT_EQ(d.reply.header.serial, expect++);
    }
  }
  EXPECT_EQ(expect, 20u);
  EXPECT_EQ(r.garbage_events(), 0u);
  EXPECT_EQ(r.buffered(), 0u);
}

TEST(Sm130Protocol, ResynchronisesAfterGarbageAndOversizedPrefixes) {
  std::vector<std::uint8_t> stream;
  const std::string junk = "\xff\xfe#garbage!\x01 noise ";
  auto add = [&](const std::vector<std::uint8_t>& v) { stream.insert(stream.end(), v.begin(), v.end()); };
  add(frame(good_payload(1)));
  stream.insert(stream.end(), junk.begin(), junk.end());
  add(frame(good_payload(2)));
  const std::string huge = "9999999999";  // announces 10 GB: never buffered
  stream.insert(stream.end(), huge.begin(), huge.end());
  stream.push_back('x');
  add(frame(good_payload(3)));
  FrameReader r(1024);
  r.append(stream.data(), stream.size());
  std::vector<std::uint32_t> serials;
  std::vector<std::uint8_t> payload;
  while (r.next(payload)) {
    const Decoded d = decode_data(payload.data(), payload.size(), DecodeOptions{});
    if (d.ok()) serials.push_back(d.reply.header.serial);
  }
  EXPECT_EQ(serials, (std::vector<std::uint32_t>{1, 2, 3}));
  EXPECT_EQ(r.garbage_events(), 2u);
  EXPECT_EQ(r.oversized(), 1u);
  EXPECT_GE(r.garbage_bytes(), junk.size());
}

TEST(Sm130Protocol, RandomBytesNeverCrashOrGrowTheBuffer) {
  std::mt19937 rng(11);
  FrameReader r(512);
  std::vector<std::uint8_t> payload, chunk(700);
  std::size_t max_buffered = 0;
  for (int round = 0; round < 2000; ++round) {
    for (auto& b : chunk) b = static_cast<std::uint8_t>(rng() % 3 == 0 ? '0' + rng() % 10 : rng());
    r.append(chunk.data(), 1 + rng() % chunk.size());
    while (r.next(payload)) {
      EXPECT_LE(payload.size(), 512u);
      (void)decode_data(payload.data(), payload.size(), DecodeOptions{});
    }
    max_buffered = std::max(max_buffered, r.buffered());
  }
  EXPECT_LE(max_buffered, 10u + 512u);  // at most one unfinished reply
}

TEST(Sm130Protocol, SerialUnwrapsAcrossTheTop) {
  SerialUnwrapper u;
  EXPECT_EQ(u.unwrap(0xfffffffeu), 0xfffffffeull);
  EXPECT_EQ(u.unwrap(0xffffffffu), 0xffffffffull);
  EXPECT_EQ(u.unwrap(0u), 0x100000000ull);
  EXPECT_EQ(u.unwrap(1u), 0x100000001ull);
  EXPECT_EQ(u.unwrap(0xffffffffu), 0xffffffffull);  // an old one: behind, not a new wrap
  EXPECT_EQ(u.unwrap(2u), 0x100000002ull);
}

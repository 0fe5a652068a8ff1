// The I-MON reply decoder and answer parsers (hal/imon_protocol.h): good replies, garbage,
// truncation, oversize, NAK, arbitrary splits, random bytes with a bounded buffer.
#include <hal/imon_protocol.h>

#include <gtest/gtest.h>

#include <random>

namespace palpation::hal::imon {
namespace {

std::vector<std::uint16_t> ramp(int pixels) {
  std::vector<std::uint16_t> v(static_cast<std::size_t>(pixels));
  for (int i = 0; i < pixels; ++i) v[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(i * 127 + 13);
  return v;
}

void append(ReplyReader& r, const std::vector<std::uint8_t>& b) { r.append(b.data(), b.size()); }

TEST(ImonProtocol, CommandsAreCrTerminated) {
  EXPECT_EQ(encode_command(command::kIdentify), "*IDN?\r");
  EXPECT_EQ(measure_command(250), "*MEASure:RAW 250\r");
  EXPECT_EQ(encode_command(command::kPixels), "*PARAmeter:PIXel?\r");
  EXPECT_EQ(layout::spectrum_reply_bytes(512), 1026u);
  EXPECT_EQ(layout::spectrum_reply_bytes(256), 514u);
}

TEST(ImonProtocol, DecodesTextAckBellNakAndSpectra) {
  for (int pixels : {256, 512}) {
    ReplyReader r(ReaderOptions{pixels, 256});
    Reply out;
    r.expect(Expect::Text);
    append(r, encode_text_reply("Ibsen Photonics,I-MON-512-USB,123,1.0"));
    ASSERT_TRUE(r.next(out));
    EXPECT_EQ(out.kind, ReplyKind::Text);
    EXPECT_EQ(out.text, "Ibsen Photonics,I-MON-512-USB,123,1.0");
    r.expect(Expect::Ack);
    append(r, {kAck});
    ASSERT_TRUE(r.next(out));
    EXPECT_EQ(out.kind, ReplyKind::Ack);
    r.expect(Expect::Bell);
    append(r, {kBell});
    ASSERT_TRUE(r.next(out));
    EXPECT_EQ(out.kind, ReplyKind::Bell);
    r.expect(Expect::Spectrum);
    append(r, encode_spectrum_reply(ramp(pixels)));
    ASSERT_TRUE(r.next(out));
    EXPECT_EQ(out.kind, ReplyKind::Spectrum);
    EXPECT_EQ(out.counts, ramp(pixels));
    append(r, {kNak});
    ASSERT_TRUE(r.next(out));
    EXPECT_EQ(out.kind, ReplyKind::Nak);
    EXPECT_FALSE(r.next(out));
    EXPECT_EQ(r.garbage_events(), 0u);
    EXPECT_EQ(r.buffered(), 0u);
  }
}

TEST(ImonProtocol, SpectrumSplitAnywhereStillDecodes) {
  const auto bytes = encode_spectrum_reply(ramp(512));
  for (std::size_t cut : {1ul, 2ul, 3ul, 511ul, 1024ul, 1025ul}) {
    ReplyReader r(ReaderOptions{512, 256});
    r.expect(Expect::Spectrum);
    Reply out;
    r.append(bytes.data(), cut);
    EXPECT_FALSE(r.next(out)) << cut;
    r.append(bytes.data() + cut, bytes.size() - cut);
    ASSERT_TRUE(r.next(out)) << cut;
    EXPECT_EQ(out.counts, ramp(512));
  }
}

TEST(ImonProtocol, GarbageBeforeARepliesIsSkippedAndCounted) {
  ReplyReader r(ReaderOptions{256, 256});
  Reply out;
  r.expect(Expect::Spectrum);
  append(r, {'x', 'y', 'z', 0x00, 0xff});
  append(r, encode_spectrum_reply(ramp(256)));
  ASSERT_TRUE(r.next(out));
  EXPECT_EQ(out.counts, ramp(256));
  EXPECT_EQ(r.garbage_events(), 1u);
  EXPECT_EQ(r.garbage_bytes(), 5u);
  // Text with garbage (a stray ACK followed by binary) before it.
  r.expect(Expect::Text);
  append(r, {kAck, 0x01, 0x02, kCr});
  append(r, encode_text_reply("512"));
  ASSERT_TRUE(r.next(out));
  EXPECT_EQ(out.text, "512");
  EXPECT_EQ(r.garbage_events(), 2u);
}

TEST(ImonProtocol, TruncatedSpectrumThenAWholeOneResynchronises) {
  ReplyReader r(ReaderOptions{256, 256});
  r.expect(Expect::Spectrum);
  auto cut = encode_spectrum_reply(ramp(256));
  cut.resize(200);
  auto whole = encode_spectrum_reply(std::vector<std::uint16_t>(256, 0x4242));  // no CR or ACK inside
  append(r, cut);
  append(r, whole);
  Reply out;
  ASSERT_TRUE(r.next(out));
  EXPECT_EQ(out.counts, std::vector<std::uint16_t>(256, 0x4242));
  EXPECT_GE(r.garbage_events(), 1u);
  EXPECT_EQ(r.buffered(), 0u);
}

TEST(ImonProtocol, LongerSpectrumThanThePixelCountIsRefused) {
  ReplyReader r(ReaderOptions{256, 256});
  r.expect(Expect::Spectrum);
  append(r, encode_spectrum_reply(std::vector<std::uint16_t>(512, 0x4242)));
  Reply out;
  EXPECT_FALSE(r.next(out));
  EXPECT_GE(r.garbage_events(), 1u);
  EXPECT_LE(r.buffered(), r.capacity_bytes());
}

TEST(ImonProtocol, OversizedTextIsRefusedWithoutGrowing) {
  ReplyReader r(ReaderOptions{512, 32});
  r.expect(Expect::Text);
  std::vector<std::uint8_t> long_text{kAck};
  long_text.insert(long_text.end(), 5000, 'a');
  append(r, long_text);
  Reply out;
  EXPECT_FALSE(r.next(out));
  EXPECT_GE(r.oversized(), 1u);
  EXPECT_LE(r.buffered(), r.capacity_bytes());
  append(r, encode_text_reply("ok"));
  ASSERT_TRUE(r.next(out));
  EXPECT_EQ(out.text, "ok");
}

TEST(ImonProtocol, RandomBytesNeverGrowTheBuffer) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> byte(0, 255), len(1, 700);
  for (Expect e : {Expect::Text, Expect::Spectrum, Expect::Ack, Expect::Bell}) {
    ReplyReader r(ReaderOptions{512, 256});
    r.expect(e);
    Reply out;
    std::vector<std::uint8_t> chunk;
    for (int k = 0; k < 300; ++k) {
      chunk.resize(static_cast<std::size_t>(len(rng)));
      for (auto& b : chunk) b = static_cast<std::uint8_t>(byte(rng));
      append(r, chunk);
      while (r.next(out)) {
        if (out.kind == ReplyKind::Spectrum) {
          ASSERT_EQ(out.counts.size(), 512u);
        }
        if (out.kind == ReplyKind::Text) {
          ASSERT_LE(out.text.size(), 256u);
        }
      }
      ASSERT_LE(r.buffered(), r.capacity_bytes());
    }
    EXPECT_GT(r.garbage_bytes(), 0u);
  }
}

TEST(ImonProtocol, AnswersParseInTheClassicLocaleOnly) {
  EXPECT_EQ(*parse_pixel_count("512"), 512);
  EXPECT_EQ(*parse_pixel_count(" 256 "), 256);
  EXPECT_FALSE(parse_pixel_count("1024"));
  EXPECT_FALSE(parse_pixel_count("51x"));
  EXPECT_FALSE(parse_pixel_count(""));
  auto range = parse_wavelength_range("1510.000,1595.125");
  ASSERT_TRUE(range) << range.error();
  EXPECT_DOUBLE_EQ((*range)[1], 1595.125);
  EXPECT_FALSE(parse_wavelength_range("1510,000;1595,125"));  // decimal commas
  EXPECT_FALSE(parse_wavelength_range("1595,1510"));
  EXPECT_FALSE(parse_wavelength_range("nan,1595"));
  const std::array<double, 6> c{1510.0, 0.1667, -3.2e-6, 1.5e-9, -2e-12, 7.25e-16};
  auto parsed = parse_coefficients(format_coefficients(c));
  ASSERT_TRUE(parsed) << parsed.error();
  EXPECT_EQ(*parsed, c);
  EXPECT_FALSE(parse_coefficients("1,2,3,4,5"));
  EXPECT_FALSE(parse_coefficients("1,2,3,4,5,inf"));
  auto bad = parse_coefficients("1,2,3,4,5,x\x01");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().find('\x01'), std::string::npos);  // control bytes never reach a message
}

}  // namespace
}  // namespace palpation::hal::imon

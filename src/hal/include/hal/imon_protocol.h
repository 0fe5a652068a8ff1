#pragma once
// The Ibsen I-MON 256/512 USB spectrometer's command protocol as pure functions over bytes (no
// USB, no clocks, no allocation the input can drive beyond the configured maxima).
// docs/force.md "I-MON protocol" says which parts are known from Ibsen's documentation and
// which are assumed; every assumed byte layout is in this header (the `layout` namespace and
// the command table) so that it can be corrected against a real device in one place.
//
// Known (Ibsen's I-MON USB command documentation, as listed in issue 15):
//  - commands are ASCII text ended by CR (0x0D): *IDN?, *PARAmeter:PIXel?,
//    *PARAmeter:SERNumber?, *CONFigure:WRANge?, *MEASure ..., *READ ...
//  - the device answers ACK (0x06) or NAK (0x15); BELL (0x07) when a measurement is done;
//  - a spectrum is 256 or 512 pixels of 16 bits;
//  - pixel -> wavelength is a fifth-order polynomial whose coefficients the device stores.
// Assumed (plausible, documented, in `layout` below):
//  - every reply starts with ACK or NAK; a query's answer follows the ACK as ASCII ended by CR;
//  - the coefficient query is *PARAmeter:FIT? answering "c0,c1,c2,c3,c4,c5" (wavelength_nm =
//    sum c_k p^k, p the 0-based pixel index);
//  - *CONFigure:WRANge? answers "start_nm,end_nm";
//  - *MEASure:RAW <exposure_us> starts one exposure (ACK at once, BELL when done);
//    *READ:RAW? returns the last finished measurement: ACK, pixels x uint16 little-endian, CR.

#include <core/result.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace palpation::hal::imon {

inline constexpr std::uint8_t kAck = 0x06;
inline constexpr std::uint8_t kBell = 0x07;
inline constexpr std::uint8_t kNak = 0x15;
inline constexpr std::uint8_t kCr = 0x0D;
inline constexpr int kPolynomialTerms = 6;  // fifth order

// The command texts (without the CR).
namespace command {
inline constexpr const char* kIdentify = "*IDN?";
inline constexpr const char* kPixels = "*PARAmeter:PIXel?";
inline constexpr const char* kSerial = "*PARAmeter:SERNumber?";
inline constexpr const char* kWavelengthRange = "*CONFigure:WRANge?";
inline constexpr const char* kFitCoefficients = "*PARAmeter:FIT?";   // assumed name
inline constexpr const char* kMeasurePrefix = "*MEASure:RAW ";        // + exposure in us (assumed form)
inline constexpr const char* kReadSpectrum = "*READ:RAW?";            // assumed form
}  // namespace command

// The assumed byte layout of a spectrum reply, in one place.
namespace layout {
inline constexpr bool kSpectrumLittleEndian = true;
inline constexpr std::size_t kSpectrumLeadBytes = 1;   // ACK
inline constexpr std::size_t kSpectrumTrailBytes = 1;  // CR
inline constexpr std::size_t spectrum_reply_bytes(int pixels) {
  return kSpectrumLeadBytes + 2 * static_cast<std::size_t>(pixels) + kSpectrumTrailBytes;
}
}  // namespace layout

// "*IDN?" -> "*IDN?\r"; a measurement request for an exposure in microseconds.
std::string encode_command(const std::string& text);
std::string measure_command(int exposure_us);

enum class Expect { Text, Spectrum, Ack, Bell };

enum class ReplyKind { Ack, Nak, Bell, Text, Spectrum };
struct Reply {
  ReplyKind kind = ReplyKind::Ack;
  std::string text;                 // Text: the answer without ACK and CR
  std::vector<std::uint16_t> counts; // Spectrum: `pixels` values
};

struct ReaderOptions {
  int pixels = 512;                  // the spectrum length the device reported
  std::size_t max_text_bytes = 256;  // a text answer longer than this is garbage
};

// A stream of replies: bytes in, whole replies out; what it looks for next is set by expect()
// (the protocol is request / answer: the client knows which answer comes). Anything that is not
// a well-formed reply is skipped up to the next byte that could start one (resynchronisation)
// and counted. The buffer never holds more than one reply's worth plus one read.
class ReplyReader {
 public:
  explicit ReplyReader(ReaderOptions options = {});
  void set_options(ReaderOptions options);
  void expect(Expect what) { expect_ = what; }
  Expect expecting() const { return expect_; }
  void append(const std::uint8_t* data, std::size_t n);
  // The next whole reply, or false (need more bytes).
  bool next(Reply& reply);
  void clear();
  std::size_t buffered() const { return buffer_.size() - start_; }
  std::size_t capacity_bytes() const;  // the most it will ever buffer
  std::uint64_t garbage_events() const { return garbage_events_; }
  std::uint64_t garbage_bytes() const { return garbage_bytes_; }
  std::uint64_t oversized() const { return oversized_; }  // text answers too long / spectra not ended by CR

 private:
  void skip(std::size_t n, bool oversize);
  ReaderOptions o_;
  Expect expect_ = Expect::Text;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  std::uint64_t garbage_events_ = 0, garbage_bytes_ = 0, oversized_ = 0;
  bool in_garbage_ = false;
  bool in_cut_ = false;  // skipping the inside of a refused reply (its NAK-valued bytes are data)
};

// Text answers, parsed in the classic locale; each failure names what was wrong.
Result<int> parse_pixel_count(const std::string& text);                 // 256 or 512
Result<std::array<double, 2>> parse_wavelength_range(const std::string& text);  // start < end, plausible
Result<std::array<double, kPolynomialTerms>> parse_coefficients(const std::string& text);
std::string printable(const std::string& text, std::size_t max_chars = 120);  // control bytes -> '?'

// pixel -> wavelength (fifth order) and its inverse.
struct WavelengthPolynomial {
  std::array<double, kPolynomialTerms> c{};  // c[k] multiplies p^k
  double at(double pixel) const;
  double slope(double pixel) const;  // nm per pixel
  // Pixel (fractional) of a wavelength within [0, pixels-1], by Newton from a linear guess; NaN
  // when outside.
  double pixel_of(double wavelength_nm, int pixels) const;
};
// The polynomial must be finite, strictly increasing over the pixels, inside [min, max] nm.
Status check_polynomial(const WavelengthPolynomial& p, int pixels, double min_nm = 1000.0, double max_nm = 2000.0);

// Encoders (the emulator, tests, fuzz seeds).
std::vector<std::uint8_t> encode_text_reply(const std::string& text);      // ACK text CR
std::vector<std::uint8_t> encode_spectrum_reply(const std::vector<std::uint16_t>& counts);
std::string format_coefficients(const std::array<double, kPolynomialTerms>& c);

}  // namespace palpation::hal::imon

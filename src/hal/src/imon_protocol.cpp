// I-MON command protocol (hal/imon_protocol.h).
#include <hal/imon_protocol.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <locale>
#include <sstream>

namespace palpation::hal::imon {

std::string encode_command(const std::string& text) { return text + static_cast<char>(kCr); }

std::string measure_command(int exposure_us) {
  return encode_command(std::string(command::kMeasurePrefix) + std::to_string(std::clamp(exposure_us, 1, 10'000'000)));
}

ReplyReader::ReplyReader(ReaderOptions options) : o_(options) {}

void ReplyReader::set_options(ReaderOptions options) {
  o_ = options;
  clear();
}

std::size_t ReplyReader::capacity_bytes() const {
  return std::max(layout::spectrum_reply_bytes(std::clamp(o_.pixels, 1, 4096)), o_.max_text_bytes + 2);
}

void ReplyReader::clear() {
  buffer_.clear();
  start_ = 0;
  in_garbage_ = in_cut_ = false;
}

void ReplyReader::append(const std::uint8_t* data, std::size_t n) {
  if (n == 0) return;
  if (start_ > 0 && (start_ >= buffer_.size() / 2 || buffer_.size() + n > 2 * capacity_bytes())) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), data, data + n);
}

void ReplyReader::skip(std::size_t n, bool oversize) {
  if (!in_garbage_) ++garbage_events_;
  if (oversize) ++oversized_;
  in_garbage_ = true;
  garbage_bytes_ += n;
  start_ += n;
}

namespace {

bool printable_text(const std::uint8_t* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (p[i] < 0x20 || p[i] > 0x7e) return false;
  return true;
}

}  // namespace

bool ReplyReader::next(Reply& reply) {
  const std::size_t pixels = static_cast<std::size_t>(std::clamp(o_.pixels, 1, 4096));
  while (start_ < buffer_.size()) {
    const std::uint8_t* p = buffer_.data() + start_;
    const std::size_t n = buffer_.size() - start_;
    const std::uint8_t b = p[0];
    // A NAK inside a reply that was refused (a cut spectrum's data) is not taken for an answer
    // where a longer reply is due; after line noise, or where a one-byte answer is due, it is.
    if (b == kNak && (!in_cut_ || expect_ == Expect::Ack || expect_ == Expect::Bell)) {
      reply = Reply{ReplyKind::Nak, {}, {}};
      start_ += 1;
      in_garbage_ = in_cut_ = false;
      return true;
    }
    if (expect_ == Expect::Bell && b == kBell) {
      reply = Reply{ReplyKind::Bell, {}, {}};
      start_ += 1;
      in_garbage_ = in_cut_ = false;
      return true;
    }
    if (b != kAck) {  // (a NAK here is one inside a refused reply)
      // Skip to the next byte that could start a reply.
      std::size_t k = 1;
      while (k < n && p[k] != kAck && p[k] != kNak && !(expect_ == Expect::Bell && p[k] == kBell)) ++k;
      if (b == kNak) k = 1;  // a NAK inside a refused reply: skip just it
      skip(k, false);
      continue;
    }
    if (expect_ == Expect::Ack || expect_ == Expect::Bell) {
      if (expect_ == Expect::Bell) {  // an ACK where a BELL was due: not a reply to anything asked
        skip(1, false);
        continue;
      }
      reply = Reply{ReplyKind::Ack, {}, {}};
      start_ += 1;
      in_garbage_ = in_cut_ = false;
      return true;
    }
    if (expect_ == Expect::Text) {
      const std::size_t limit = std::min(n, o_.max_text_bytes + 2);
      std::size_t cr = 1;
      while (cr < limit && p[cr] != kCr) ++cr;
      if (cr >= limit) {
        if (n >= o_.max_text_bytes + 2) {
          in_cut_ = true;
          skip(1, true);  // no CR within the longest answer: oversized
          continue;
        }
        return false;
      }
      if (!printable_text(p + 1, cr - 1)) {
        in_cut_ = true;
        skip(1, false);
        continue;
      }
      reply = Reply{ReplyKind::Text, std::string(reinterpret_cast<const char*>(p + 1), cr - 1), {}};
      start_ += cr + 1;
      in_garbage_ = in_cut_ = false;
      return true;
    }
    // Spectrum: ACK, pixels x 16 bits, CR.
    const std::size_t whole = layout::spectrum_reply_bytes(static_cast<int>(pixels));
    if (n < whole) return false;
    if (p[whole - 1] != kCr) {
      in_cut_ = true;
      skip(1, false);  // not ended where it must be: a cut, longer or shifted reply
      continue;
    }
    reply.kind = ReplyKind::Spectrum;
    reply.text.clear();
    reply.counts.resize(pixels);
    const std::uint8_t* d = p + layout::kSpectrumLeadBytes;
    for (std::size_t i = 0; i < pixels; ++i) {
      const std::uint16_t lo = layout::kSpectrumLittleEndian ? d[2 * i] : d[2 * i + 1];
      const std::uint16_t hi = layout::kSpectrumLittleEndian ? d[2 * i + 1] : d[2 * i];
      reply.counts[i] = static_cast<std::uint16_t>(lo | (hi << 8));
    }
    start_ += whole;
    in_garbage_ = in_cut_ = false;
    return true;
  }
  return false;
}

namespace {

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t')) --b;
  return s.substr(a, b - a);
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::size_t a = 0;
  for (;;) {
    const auto c = s.find(',', a);
    out.push_back(trim(s.substr(a, c == std::string::npos ? std::string::npos : c - a)));
    if (c == std::string::npos) break;
    a = c + 1;
    if (out.size() > 16) break;
  }
  return out;
}

// A finite double in the classic locale ("1.5e-3"); no locale, no partial parse.
bool parse_double(const std::string& text, double& out) {
  if (text.empty() || text.size() > 40) return false;
  std::istringstream in(text);
  in.imbue(std::locale::classic());
  in >> out;
  if (in.fail() || !std::isfinite(out)) return false;
  in >> std::ws;
  return in.eof();
}

}  // namespace

std::string printable(const std::string& text, std::size_t max_chars) {
  std::string out = text.substr(0, max_chars);
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  return out;
}

Result<int> parse_pixel_count(const std::string& text) {
  const std::string t = trim(text);
  int v = 0;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (r.ec != std::errc() || r.ptr != t.data() + t.size())
    return Error{"pixel count '" + printable(text) + "' is not a number"};
  if (v != 256 && v != 512) return Error{"pixel count " + std::to_string(v) + " is not 256 or 512"};
  return v;
}

Result<std::array<double, 2>> parse_wavelength_range(const std::string& text) {
  const auto parts = split_commas(text);
  std::array<double, 2> r{};
  if (parts.size() != 2 || !parse_double(parts[0], r[0]) || !parse_double(parts[1], r[1]))
    return Error{"wavelength range '" + printable(text) + "' is not 'start_nm,end_nm'"};
  if (!(r[0] >= 200.0 && r[1] <= 3000.0 && r[1] - r[0] >= 1.0))
    return Error{"wavelength range '" + printable(text) + "' is not plausible"};
  return r;
}

Result<std::array<double, kPolynomialTerms>> parse_coefficients(const std::string& text) {
  const auto parts = split_commas(text);
  std::array<double, kPolynomialTerms> c{};
  if (parts.size() != kPolynomialTerms)
    return Error{"wavelength coefficients '" + printable(text) + "': expected 6 comma-separated numbers"};
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (!parse_double(parts[i], c[i]))
      return Error{"wavelength coefficient " + std::to_string(i) + " '" + printable(parts[i]) + "' is not a finite number"};
  return c;
}

double WavelengthPolynomial::at(double pixel) const {
  double v = 0.0;
  for (int k = kPolynomialTerms - 1; k >= 0; --k) v = v * pixel + c[static_cast<std::size_t>(k)];
  return v;
}

double WavelengthPolynomial::slope(double pixel) const {
  double v = 0.0;
  for (int k = kPolynomialTerms - 1; k >= 1; --k) v = v * pixel + k * c[static_cast<std::size_t>(k)];
  return v;
}

double WavelengthPolynomial::pixel_of(double wavelength_nm, int pixels) const {
  const double last = pixels - 1;
  const double w0 = at(0.0), w1 = at(last);
  if (!std::isfinite(wavelength_nm) || !(w1 > w0) || wavelength_nm < w0 || wavelength_nm > w1)
    return std::numeric_limits<double>::quiet_NaN();
  double p = (wavelength_nm - w0) / (w1 - w0) * last;
  for (int i = 0; i < 30; ++i) {
    const double s = slope(p);
    if (!(s > 0)) break;
    const double step = (at(p) - wavelength_nm) / s;
    p = std::clamp(p - step, 0.0, last);
    if (std::abs(step) < 1e-10) break;
  }
  return p;
}

Status check_polynomial(const WavelengthPolynomial& p, int pixels, double min_nm, double max_nm) {
  for (double c : p.c)
    if (!std::isfinite(c)) return Status::failure("wavelength polynomial has a coefficient that is not finite");
  double prev = p.at(0.0);
  if (!(prev >= min_nm && prev <= max_nm)) return Status::failure("wavelength polynomial: pixel 0 is outside the plausible range");
  for (int i = 1; i < pixels; ++i) {
    const double w = p.at(i);
    if (!(w > prev)) return Status::failure("wavelength polynomial is not increasing at pixel " + std::to_string(i));
    if (w > max_nm) return Status::failure("wavelength polynomial leaves the plausible range at pixel " + std::to_string(i));
    prev = w;
  }
  return Status::success();
}

std::vector<std::uint8_t> encode_text_reply(const std::string& text) {
  std::vector<std::uint8_t> out;
  out.reserve(text.size() + 2);
  out.push_back(kAck);
  out.insert(out.end(), text.begin(), text.end());
  out.push_back(kCr);
  return out;
}

std::vector<std::uint8_t> encode_spectrum_reply(const std::vector<std::uint16_t>& counts) {
  std::vector<std::uint8_t> out;
  out.reserve(layout::spectrum_reply_bytes(static_cast<int>(counts.size())));
  out.push_back(kAck);
  for (std::uint16_t v : counts) {
    const auto lo = static_cast<std::uint8_t>(v & 0xff), hi = static_cast<std::uint8_t>(v >> 8);
    out.push_back(layout::kSpectrumLittleEndian ? lo : hi);
    out.push_back(layout::kSpectrumLittleEndian ? hi : lo);
  }
  out.push_back(kCr);
  return out;
}

std::string format_coefficients(const std::array<double, kPolynomialTerms>& c) {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out.precision(17);
  for (std::size_t i = 0; i < c.size(); ++i) out << (i ? "," : "") << c[i];
  return out.str();
}

}  // namespace palpation::hal::imon

#pragma once
// Fuzz entry for the I-MON reply decoder, answer parsers and peak fit (hal/imon_protocol.h,
// hal/imon_peaks.h), shared by the libFuzzer target fuzz_imon.cpp (clang) and the corpus replay
// in hal_tests (ImonFuzzCorpus.*). The input's first byte chooses the pixel count (256 / 512);
// the rest is a byte stream as the FTDI bridge would deliver it, fed in chunks whose sizes and
// the reply kind expected come from the input itself. What must hold for any input: no crash
// (the sanitizers watch), a buffer never above one reply's worth after draining, spectra of
// exactly the pixel count that encode back to the same bytes, text answers printable and
// bounded, parser refusals with a one-line message, and every accepted peak finite and near its
// window. Returns "" or what went wrong.

#include <hal/imon_peaks.h>
#include <hal/imon_protocol.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace palpation::fuzz {

inline std::string imon_check_text(const std::string& text) {
  namespace im = hal::imon;
  for (char c : text)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) return "text answer with a control byte";
  auto one_line = [](const std::string& m) { return !m.empty() && m.find('\n') == std::string::npos && m.find('\r') == std::string::npos; };
  if (auto p = im::parse_pixel_count(text); !p && !one_line(p.error())) return "pixel-count refusal not one line";
  if (auto r = im::parse_wavelength_range(text); r) {
    if (!((*r)[0] < (*r)[1]) || !std::isfinite((*r)[0]) || !std::isfinite((*r)[1])) return "implausible range accepted";
  } else if (!one_line(r.error())) {
    return "range refusal not one line";
  }
  if (auto c = im::parse_coefficients(text); c) {
    for (double v : *c)
      if (!std::isfinite(v)) return "coefficient not finite accepted";
  } else if (!one_line(c.error())) {
    return "coefficient refusal not one line";
  }
  return "";
}

inline std::string imon_check_spectrum(const std::vector<std::uint16_t>& counts, int pixels) {
  namespace im = hal::imon;
  if (counts.size() != static_cast<std::size_t>(pixels)) return "spectrum of the wrong length";
  const auto again = im::encode_spectrum_reply(counts);
  im::ReplyReader r(im::ReaderOptions{pixels, 256});
  r.expect(im::Expect::Spectrum);
  r.append(again.data(), again.size());
  im::Reply back;
  if (!r.next(back) || back.kind != im::ReplyKind::Spectrum || back.counts != counts) return "spectrum does not encode back";
  const im::WavelengthPolynomial poly = im::example_polynomial(pixels);
  for (im::PeakMethod m : {im::PeakMethod::Gaussian, im::PeakMethod::Centroid}) {
    im::PeakFitOptions o;
    o.method = m;
    const im::PeakFit fit = im::find_fbg_peaks(counts, poly, o);
    if (!fit.ok) {
      if (fit.message.empty() || fit.message.find('\n') != std::string::npos) return "peak refusal without a one-line message";
      continue;
    }
    for (int i = 0; i < 4; ++i) {
      const double w = fit.wavelength_nm[static_cast<std::size_t>(i)];
      const auto& win = o.windows_nm[static_cast<std::size_t>(i)];
      if (!std::isfinite(w) || w < win.min_nm - 5.0 || w > win.max_nm + 5.0) return "peak accepted far outside its window";
    }
  }
  return "";
}

inline std::string imon_one_input(const std::uint8_t* data, std::size_t size) {
  namespace im = hal::imon;
  if (size == 0) return "";
  const int pixels = (data[0] & 1) ? 512 : 256;
  im::ReplyReader reader(im::ReaderOptions{pixels, 64});
  const im::Expect kinds[4] = {im::Expect::Text, im::Expect::Spectrum, im::Expect::Ack, im::Expect::Bell};
  im::Reply reply;
  std::size_t pos = 1, k = 0;
  while (pos < size) {
    const std::uint8_t ctl = data[k++ % size];
    reader.expect(kinds[(ctl >> 6) & 3]);
    const std::size_t n = std::min<std::size_t>(size - pos, 1 + ctl % 48 * 23);
    reader.append(data + pos, n);
    pos += n;
    while (reader.next(reply)) {
      if (reply.kind == im::ReplyKind::Spectrum) {
        if (auto p = imon_check_spectrum(reply.counts, pixels); !p.empty()) return p;
      } else if (reply.kind == im::ReplyKind::Text) {
        if (reply.text.size() > 64) return "text answer above the maximum";
        if (auto p = imon_check_text(reply.text); !p.empty()) return p;
      }
    }
    if (reader.buffered() > reader.capacity_bytes()) return "reader buffer grew beyond one reply";
  }
  return "";
}

}  // namespace palpation::fuzz

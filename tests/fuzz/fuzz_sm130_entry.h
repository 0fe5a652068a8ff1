#pragma once
// Fuzz entry for the sm130 reply framing and #GET_DATA decoder (hal/sm130_protocol.h), shared by
// the libFuzzer target fuzz_sm130.cpp (clang) and the corpus replay in hal_tests
// (Sm130FuzzCorpus.*). The input is a byte stream as a socket would deliver it, fed in chunks
// whose sizes come from the input itself. What must hold for any input: no crash (the
// sanitizers watch), no payload above the maximum, a bounded buffer, refusals with a one-line
// message, and every accepted reply carries four finite wavelengths inside the plausible range
// that encode back to the same reply. Returns "" or what went wrong.

#include <hal/sm130_protocol.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace palpation::fuzz {

inline std::string sm130_check_payload(const std::vector<std::uint8_t>& payload, const hal::sm130::DecodeOptions& o) {
  namespace sm = hal::sm130;
  const sm::Decoded d = sm::decode_data(payload.data(), payload.size(), o);
  if (!d.ok()) {
    if (d.message.empty() || d.message.find('\n') != std::string::npos) return "refusal without a one-line message";
    return "";
  }
  for (double w : d.reply.wavelength_nm)
    if (!std::isfinite(w) || w < o.min_wavelength_nm || w > o.max_wavelength_nm) return "accepted an implausible wavelength";
  // The four accepted peaks, encoded again with the same header, decode to the same values.
  std::vector<std::uint32_t> raw;
  for (double w : d.reply.wavelength_nm)
    raw.push_back(static_cast<std::uint32_t>(std::llround(w * static_cast<double>(d.reply.header.granularity))));
  sm::Header h = d.reply.header;
  std::uint32_t extra = h.peak_count - 4;  // further peaks (other channels' layouts) as zeros
  while (extra-- > 0 && raw.size() < 1024) raw.push_back(0);
  const auto again = sm::encode_data(h, raw);
  const sm::Decoded d2 = sm::decode_data(again.data(), again.size(), o);
  if (!d2.ok()) return "re-encoded reply refused: " + d2.message;
  for (int i = 0; i < 4; ++i)
    if (d2.reply.wavelength_nm[static_cast<std::size_t>(i)] != d.reply.wavelength_nm[static_cast<std::size_t>(i)])
      return "re-encoded wavelength differs";
  if (d2.reply.header.serial != d.reply.header.serial) return "re-encoded serial differs";
  return "";
}

inline std::string sm130_one_input(const std::uint8_t* data, std::size_t size) {
  namespace sm = hal::sm130;
  sm::DecodeOptions o;
  o.max_payload_bytes = 600;
  // The whole input as one payload.
  if (size > 0) {
    std::vector<std::uint8_t> whole(data, data + size);
    if (auto p = sm130_check_payload(whole, o); !p.empty()) return p;
  }
  // The input as a stream, in chunks of 1..64 bytes (sizes from the input's own bytes).
  sm::FrameReader reader(o.max_payload_bytes);
  std::vector<std::uint8_t> payload;
  std::size_t pos = 0, k = 0;
  while (pos < size) {
    const std::size_t n = std::min<std::size_t>(size - pos, 1 + data[k++ % size] % 64);
    reader.append(data + pos, n);
    pos += n;
    while (reader.next(payload)) {
      if (payload.size() > o.max_payload_bytes) return "payload above the maximum";
      if (auto p = sm130_check_payload(payload, o); !p.empty()) return p;
    }
    if (reader.buffered() > sm::kLengthDigits + o.max_payload_bytes) return "reader buffer grew beyond one reply";
  }
  return "";
}

}  // namespace palpation::fuzz

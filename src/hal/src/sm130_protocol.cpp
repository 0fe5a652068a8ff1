// The sm130 reply framing and #GET_DATA decoder (hal/sm130_protocol.h).
#include <hal/sm130_protocol.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace palpation::hal::sm130 {
namespace {

std::uint32_t dword(const std::uint8_t* p, int index) {
  const std::uint8_t* b = p + 4 * index;
  return static_cast<std::uint32_t>(b[0]) | (static_cast<std::uint32_t>(b[1]) << 8) |
         (static_cast<std::uint32_t>(b[2]) << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
}

void put_dword(std::vector<std::uint8_t>& out, int index, std::uint32_t v) {
  std::uint8_t* b = out.data() + 4 * index;
  b[0] = static_cast<std::uint8_t>(v);
  b[1] = static_cast<std::uint8_t>(v >> 8);
  b[2] = static_cast<std::uint8_t>(v >> 16);
  b[3] = static_cast<std::uint8_t>(v >> 24);
}

Decoded refuse(Refusal r, std::string message) {
  Decoded d;
  d.refusal = r;
  d.message = std::move(message);
  return d;
}

bool is_digit(std::uint8_t c) { return c >= '0' && c <= '9'; }

// Can a length prefix start at p (as far as the bytes we have tell)?
bool could_start_prefix(const std::uint8_t* p, std::size_t avail) {
  const std::size_t k = std::min(avail, kLengthDigits);
  bool seen_digit = false;
  for (std::size_t i = 0; i < k; ++i) {
    if (is_digit(p[i])) {
      seen_digit = true;
    } else if (p[i] != ' ' || seen_digit) {
      return false;
    }
  }
  return true;
}

}  // namespace

const char* to_string(Refusal r) {
  switch (r) {
    case Refusal::None: return "ok";
    case Refusal::Truncated: return "truncated";
    case Refusal::Oversized: return "oversized";
    case Refusal::Garbage: return "garbage";
    case Refusal::WrongChannelCount: return "wrong channel count";
    case Refusal::BadWavelength: return "bad wavelength";
    case Refusal::DeviceError: return "device error";
  }
  return "?";
}

Decoded decode_header(const std::uint8_t* p, std::size_t n) {
  if (p == nullptr || n < kHeaderBytes)
    return refuse(Refusal::Truncated, "sm130: reply of " + std::to_string(n) + " bytes is shorter than the 88-byte header");
  Decoded d;
  Header& h = d.reply.header;
  h.peak_count = dword(p, 3);
  const std::uint32_t c12 = dword(p, 4), c34 = dword(p, 5);
  h.peaks_per_channel = {static_cast<std::uint16_t>(c12 & 0xffffu), static_cast<std::uint16_t>(c12 >> 16),
                         static_cast<std::uint16_t>(c34 & 0xffffu), static_cast<std::uint16_t>(c34 >> 16)};
  h.serial = dword(p, 7);
  h.timestamp_us = dword(p, 8);
  h.timestamp_s = dword(p, 9);
  h.error_code = static_cast<std::uint8_t>(dword(p, 11) >> 24);
  const std::uint32_t d12 = dword(p, 12);
  h.buffer_percent = static_cast<std::uint8_t>(d12 & 0xffu);
  h.header_version = static_cast<std::uint8_t>((d12 >> 8) & 0xffu);
  h.header_length = static_cast<std::uint16_t>(d12 >> 16);
  h.granularity = dword(p, 18);
  h.start_wavelength_raw = dword(p, 20);
  h.end_wavelength_raw = dword(p, 21);
  return d;
}

Decoded decode_data(const std::uint8_t* p, std::size_t n, const DecodeOptions& o) {
  if (n > o.max_payload_bytes)
    return refuse(Refusal::Oversized, "sm130: reply of " + std::to_string(n) + " bytes exceeds " +
                                          std::to_string(o.max_payload_bytes));
  Decoded d = decode_header(p, n);
  if (!d.ok()) return d;
  const Header& h = d.reply.header;
  const std::size_t header_len = h.header_length == 0 ? kHeaderBytes : h.header_length;
  if (header_len < kHeaderBytes || header_len > n)
    return refuse(Refusal::Truncated, "sm130: header length " + std::to_string(header_len) + " does not fit a reply of " +
                                          std::to_string(n) + " bytes");
  std::uint64_t per_channel_sum = 0;
  for (auto c : h.peaks_per_channel) per_channel_sum += c;
  if (per_channel_sum != h.peak_count)
    return refuse(Refusal::Garbage, "sm130: peak count " + std::to_string(h.peak_count) +
                                        " disagrees with the per-channel counts (" + std::to_string(per_channel_sum) + ")");
  // Truncation first (the counts announce more than came), then the layout.
  const std::uint64_t need = static_cast<std::uint64_t>(header_len) + 4ull * h.peak_count;
  if (need > n)
    return refuse(Refusal::Truncated, "sm130: " + std::to_string(h.peak_count) + " peaks need " + std::to_string(need) +
                                          " bytes, the reply has " + std::to_string(n));
  if (h.error_code != 0)
    return refuse(Refusal::DeviceError, "sm130: interrogator error code " + std::to_string(h.error_code));
  if (h.peaks_per_channel != o.expected_peaks_per_channel) {
    std::string got, want;
    for (int c = 0; c < kChannels; ++c) {
      got += (c ? "," : "") + std::to_string(h.peaks_per_channel[static_cast<std::size_t>(c)]);
      want += (c ? "," : "") + std::to_string(o.expected_peaks_per_channel[static_cast<std::size_t>(c)]);
    }
    return refuse(Refusal::WrongChannelCount, "sm130: peaks per channel " + got + ", expected " + want);
  }
  if (h.granularity == 0) return refuse(Refusal::Garbage, "sm130: granularity 0");
  if (h.peak_count < static_cast<std::uint32_t>(kFbgs))
    return refuse(Refusal::WrongChannelCount, "sm130: " + std::to_string(h.peak_count) + " peaks, the tool has " +
                                                  std::to_string(kFbgs));
  const double g = static_cast<double>(h.granularity);
  const double start_nm = static_cast<double>(h.start_wavelength_raw) / g;
  const double end_nm = static_cast<double>(h.end_wavelength_raw) / g;
  const bool window_known = h.end_wavelength_raw > h.start_wavelength_raw;
  const std::uint8_t* peaks = p + header_len;
  for (int i = 0; i < kFbgs; ++i) {
    const std::uint32_t raw = dword(peaks, i);
    const double wl = static_cast<double>(raw) / g;
    if (!std::isfinite(wl) || wl < o.min_wavelength_nm || wl > o.max_wavelength_nm)
      return refuse(Refusal::BadWavelength, "sm130: FBG " + std::to_string(i + 1) + " at " + std::to_string(wl) +
                                                " nm is outside " + std::to_string(o.min_wavelength_nm) + "-" +
                                                std::to_string(o.max_wavelength_nm) + " nm");
    if (window_known && (wl <= start_nm || wl >= end_nm)) d.reply.at_window_edge = true;
    d.reply.wavelength_nm[static_cast<std::size_t>(i)] = wl;
  }
  return d;
}

FrameScan scan_frame(const std::uint8_t* data, std::size_t n, std::size_t max_payload_bytes) {
  FrameScan s;
  if (n == 0 || data == nullptr) return s;
  if (!could_start_prefix(data, n)) {
    // Skip to the next byte that could start a prefix.
    std::size_t skip = 1;
    while (skip < n && !could_start_prefix(data + skip, n - skip)) ++skip;
    s.status = FrameStatus::Garbage;
    s.consumed = skip;
    s.refusal = Refusal::Garbage;
    return s;
  }
  // Spaces then ten digits: the spaces are the tail of something else (junk ending in a blank).
  std::size_t spaces = 0;
  while (spaces < n && spaces < kLengthDigits && data[spaces] == ' ') ++spaces;
  if (spaces > 0) {
    std::size_t digits = 0;
    while (spaces + digits < n && digits < kLengthDigits && is_digit(data[spaces + digits])) ++digits;
    if (digits == kLengthDigits) {
      s.status = FrameStatus::Garbage;
      s.consumed = spaces;
      s.refusal = Refusal::Garbage;
      return s;
    }
    if (spaces + digits == n) return s;  // NeedMore: cannot tell yet
  }
  if (n < kLengthDigits) return s;  // NeedMore
  std::uint64_t len = 0;
  bool any_digit = false;
  for (std::size_t i = 0; i < kLengthDigits; ++i) {
    if (is_digit(data[i])) {
      any_digit = true;
      len = len * 10 + static_cast<std::uint64_t>(data[i] - '0');
    }
  }
  if (!any_digit) {  // ten spaces
    s.status = FrameStatus::Garbage;
    s.consumed = 1;
    s.refusal = Refusal::Garbage;
    return s;
  }
  if (len > max_payload_bytes) {
    s.status = FrameStatus::Garbage;
    s.consumed = 1;  // resynchronise from the next byte: the announced payload is never buffered
    s.refusal = Refusal::Oversized;
    return s;
  }
  if (n - kLengthDigits < len) return s;  // NeedMore
  s.status = FrameStatus::Frame;
  s.payload_offset = kLengthDigits;
  s.payload_bytes = static_cast<std::size_t>(len);
  s.consumed = kLengthDigits + s.payload_bytes;
  return s;
}

void FrameReader::append(const std::uint8_t* data, std::size_t n) {
  if (n == 0) return;
  // Compact before growing: the buffer holds at most one unfinished reply plus what was read.
  if (start_ > 0 && (start_ >= buffer_.size() / 2 || buffer_.size() + n > buffer_.capacity())) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), data, data + n);
}

bool FrameReader::next(std::vector<std::uint8_t>& payload) {
  while (start_ < buffer_.size()) {
    const FrameScan s = scan_frame(buffer_.data() + start_, buffer_.size() - start_, max_payload_);
    if (s.status == FrameStatus::NeedMore) return false;
    if (s.status == FrameStatus::Garbage) {
      if (!in_garbage_) ++garbage_events_;
      if (s.refusal == Refusal::Oversized && !in_garbage_) ++oversized_;
      in_garbage_ = true;
      garbage_bytes_ += s.consumed;
      start_ += s.consumed;
      continue;
    }
    in_garbage_ = false;
    payload.assign(buffer_.begin() + static_cast<std::ptrdiff_t>(start_ + s.payload_offset),
                   buffer_.begin() + static_cast<std::ptrdiff_t>(start_ + s.payload_offset + s.payload_bytes));
    start_ += s.consumed;
    if (start_ == buffer_.size()) clear();
    return true;
  }
  clear();
  return false;
}

std::string length_prefix(std::size_t payload_bytes) {
  std::string digits = std::to_string(payload_bytes);
  if (digits.size() > kLengthDigits) digits = digits.substr(digits.size() - kLengthDigits);
  return std::string(kLengthDigits - digits.size(), '0') + digits;
}

std::vector<std::uint8_t> encode_header(const Header& h) {
  std::vector<std::uint8_t> out(kHeaderBytes, 0);
  put_dword(out, 3, h.peak_count);
  put_dword(out, 4, static_cast<std::uint32_t>(h.peaks_per_channel[0]) | (static_cast<std::uint32_t>(h.peaks_per_channel[1]) << 16));
  put_dword(out, 5, static_cast<std::uint32_t>(h.peaks_per_channel[2]) | (static_cast<std::uint32_t>(h.peaks_per_channel[3]) << 16));
  put_dword(out, 7, h.serial);
  put_dword(out, 8, h.timestamp_us);
  put_dword(out, 9, h.timestamp_s);
  put_dword(out, 11, static_cast<std::uint32_t>(h.error_code) << 24);
  put_dword(out, 12, static_cast<std::uint32_t>(h.buffer_percent) | (static_cast<std::uint32_t>(h.header_version) << 8) |
                         (static_cast<std::uint32_t>(h.header_length) << 16));
  put_dword(out, 18, h.granularity);
  put_dword(out, 20, h.start_wavelength_raw);
  put_dword(out, 21, h.end_wavelength_raw);
  return out;
}

std::vector<std::uint8_t> encode_data(Header h, const std::vector<std::uint32_t>& peaks_raw) {
  h.peak_count = static_cast<std::uint32_t>(peaks_raw.size());
  h.header_length = static_cast<std::uint16_t>(kHeaderBytes);
  std::vector<std::uint8_t> out = encode_header(h);
  out.resize(kHeaderBytes + 4 * peaks_raw.size());
  for (std::size_t i = 0; i < peaks_raw.size(); ++i) put_dword(out, static_cast<int>(kHeaderBytes / 4 + i), peaks_raw[i]);
  return out;
}

std::vector<std::uint8_t> frame(const std::vector<std::uint8_t>& payload) {
  const std::string prefix = length_prefix(payload.size());
  std::vector<std::uint8_t> out(prefix.begin(), prefix.end());
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

std::vector<std::uint8_t> frame(const std::string& text) {
  return frame(std::vector<std::uint8_t>(text.begin(), text.end()));
}

std::uint64_t SerialUnwrapper::unwrap(std::uint32_t serial) {
  if (!have_) {
    have_ = true;
    last_ = serial;
    return serial;
  }
  // Forward distance modulo 2^32 below half the range: forward (possibly across the wrap).
  const std::uint32_t forward = serial - last_;
  if (forward < 0x80000000u) {
    if (serial < last_) high_ += 0x100000000ull;
    last_ = serial;
    return high_ | serial;
  }
  // Behind the newest: an old sample (a repeat); before the current wrap epoch when larger.
  if (serial > last_ && high_ >= 0x100000000ull) return (high_ - 0x100000000ull) | serial;
  return high_ | serial;
}

}  // namespace palpation::hal::sm130

#pragma once
// The Micron Optics sm130 interrogator's TCP protocol (docs/force.md "sm130 protocol" gives the
// sources of these facts). Pure functions over bytes: no sockets, no clocks, no allocation that
// the input size can drive beyond the configured maxima.
//
//  - Commands are ASCII lines "#CMD [args]\n" (#IDN?, #GET_SN, #GET_DATA, #GET_UNBUFFERED_DATA).
//  - Every reply is a 10-character ASCII decimal length, then that many bytes.
//  - The #GET_DATA reply: an 88-byte little-endian header of 22 DWORDs, then one uint32 per
//    peak (channel 1's peaks first), wavelength_nm = value / granularity.
//      DWORD 3       FBG peak count (all channels)
//      DWORDs 4-5    peaks per channel as u16: ch1, ch2 (DWORD 4), ch3, ch4 (DWORD 5)
//      DWORD 7       acquisition serial number
//      DWORDs 8 / 9  timestamp: microseconds / seconds
//      DWORD 11      top byte: error code (0 = no error)
//      DWORD 12      byte 0: % buffer used, byte 1: header version, bytes 2-3: header length
//      DWORD 18      granularity (counts per nm)
//      DWORDs 20/21  start / end wavelength of the scan (same units as the peaks)

#include <core/result.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace palpation::hal::sm130 {

inline constexpr int kDefaultPort = 1852;
inline constexpr std::size_t kLengthDigits = 10;
inline constexpr std::size_t kHeaderBytes = 88;
inline constexpr int kChannels = 4;
inline constexpr int kFbgs = 4;  // peaks of the sensorized needle driver (thesis 2.2.1.1.2)

struct Header {
  std::uint32_t peak_count = 0;
  std::array<std::uint16_t, kChannels> peaks_per_channel{};
  std::uint32_t serial = 0;
  std::uint32_t timestamp_us = 0;
  std::uint32_t timestamp_s = 0;
  std::uint8_t error_code = 0;
  std::uint8_t buffer_percent = 0;
  std::uint8_t header_version = 0;
  std::uint16_t header_length = 0;
  std::uint32_t granularity = 0;
  std::uint32_t start_wavelength_raw = 0;
  std::uint32_t end_wavelength_raw = 0;
  double timestamp_s_total() const { return static_cast<double>(timestamp_s) + 1e-6 * static_cast<double>(timestamp_us); }
};

struct DecodeOptions {
  // Which peaks the tool's four FBGs are: the header's per-channel counts must be exactly these
  // (otherwise "wrong channel count"); FBG i is the i-th peak in channel order.
  std::array<std::uint16_t, kChannels> expected_peaks_per_channel{1, 1, 1, 1};
  // Plausible peaks (C band, wider than the sm130's 1510-1590 nm scan): anything else is refused.
  double min_wavelength_nm = 1400.0;
  double max_wavelength_nm = 1700.0;
  // A reply longer than this is refused as oversized without being buffered.
  std::size_t max_payload_bytes = kHeaderBytes + 4 * 256;
};

// Why a reply was refused: each a counter of the client's statistics.
enum class Refusal { None, Truncated, Oversized, Garbage, WrongChannelCount, BadWavelength, DeviceError };
const char* to_string(Refusal r);

struct DataReply {
  Header header;
  std::array<double, kFbgs> wavelength_nm{};
  // A peak at the very edge of the scan window (or beyond it): the grating may have left the
  // window, the value is unreliable (the sample's out_of_range flag).
  bool at_window_edge = false;
};

struct Decoded {
  Refusal refusal = Refusal::None;
  std::string message;  // one line when refused
  DataReply reply;
  bool ok() const { return refusal == Refusal::None; }
};

// The 88-byte header; `n` must be >= kHeaderBytes (else Truncated).
Decoded decode_header(const std::uint8_t* payload, std::size_t n);
// A whole #GET_DATA payload (without the length prefix) to the four FBG wavelengths.
Decoded decode_data(const std::uint8_t* payload, std::size_t n, const DecodeOptions& options);

// Framing of replies in a byte stream: the 10-character length, then the payload.
enum class FrameStatus { NeedMore, Frame, Garbage };
struct FrameScan {
  FrameStatus status = FrameStatus::NeedMore;
  std::size_t consumed = 0;        // bytes to drop from the front (Frame: prefix + payload; Garbage: up to a plausible prefix)
  std::size_t payload_offset = 0;  // Frame: payload starts here
  std::size_t payload_bytes = 0;
  Refusal refusal = Refusal::None; // Garbage: Garbage or Oversized
};
// The length prefix is ten characters: decimal digits, optionally led by spaces. A prefix that is
// not, or announces more than max_payload_bytes, is garbage: `consumed` skips to the next
// position that could start a prefix (resynchronisation); never reads past n.
FrameScan scan_frame(const std::uint8_t* data, std::size_t n, std::size_t max_payload_bytes);

// A stream of replies: bytes in, whole payloads out, bounded buffer, refused bytes counted.
class FrameReader {
 public:
  explicit FrameReader(std::size_t max_payload_bytes) : max_payload_(max_payload_bytes) {}
  void append(const std::uint8_t* data, std::size_t n);
  // The next whole payload, or false (need more bytes). Garbage is skipped and counted.
  bool next(std::vector<std::uint8_t>& payload);
  void clear() { buffer_.clear(); start_ = 0; }
  std::size_t buffered() const { return buffer_.size() - start_; }
  std::uint64_t garbage_bytes() const { return garbage_bytes_; }
  std::uint64_t garbage_events() const { return garbage_events_; }
  std::uint64_t oversized() const { return oversized_; }

 private:
  std::size_t max_payload_;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  std::uint64_t garbage_bytes_ = 0;
  std::uint64_t garbage_events_ = 0;
  std::uint64_t oversized_ = 0;
  bool in_garbage_ = false;
};

// Encoders (the simulated server, tests, fuzz seeds).
std::string length_prefix(std::size_t payload_bytes);  // "0000000104"
std::vector<std::uint8_t> encode_header(const Header& h);
// Header + peaks; fills peak_count and header_length from the data.
std::vector<std::uint8_t> encode_data(Header h, const std::vector<std::uint32_t>& peaks_raw);
std::vector<std::uint8_t> frame(const std::vector<std::uint8_t>& payload);
std::vector<std::uint8_t> frame(const std::string& text);

// Unwraps the 32-bit acquisition serial into a 64-bit count (wraps forward only).
class SerialUnwrapper {
 public:
  std::uint64_t unwrap(std::uint32_t serial);
  void reset() { have_ = false; }

 private:
  bool have_ = false;
  std::uint32_t last_ = 0;
  std::uint64_t high_ = 0;
};

}  // namespace palpation::hal::sm130

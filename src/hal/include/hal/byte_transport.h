#pragma once
// The narrow seam between a network interrogator backend and the operating system: a byte
// stream that connects with a timeout and never blocks longer than it is told. The real one is a
// POSIX TCP socket (make_tcp_transport); tests may put anything behind it.

#include <core/result.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace palpation::hal {

class ByteTransport {
 public:
  virtual ~ByteTransport() = default;
  // Connects (closing any previous connection); fails after timeout_s with "timeout".
  virtual Status connect(const std::string& host, int port, double timeout_s) = 0;
  // Writes all n bytes or fails (peer gone, or not writable within timeout_s).
  virtual Status write_all(const std::uint8_t* data, std::size_t n, double timeout_s) = 0;
  // Reads what is there, waiting up to timeout_s for the first byte: the count (0 = nothing
  // arrived in time), or a failure when the peer closed the connection or it broke.
  virtual Result<std::size_t> read_some(std::uint8_t* buffer, std::size_t capacity, double timeout_s) = 0;
  virtual void close() = 0;
  virtual bool connected() const = 0;
};

// Non-blocking TCP socket with poll(): connect timeout, TCP_NODELAY, no SIGPIPE.
std::unique_ptr<ByteTransport> make_tcp_transport();

}  // namespace palpation::hal

// POSIX TCP behind hal::ByteTransport: non-blocking socket, poll() for every wait.
#include <hal/byte_transport.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <time.h>
#include <sys/socket.h>
#include <unistd.h>

#include "device_time.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

namespace palpation::hal {
namespace {

using Steady = std::chrono::steady_clock;

// Waits for `events` on fd until the deadline (microsecond resolution, ppoll): >0 ready, 0 timeout, <0 error.
int wait_fd(int fd, short events, Steady::time_point deadline) {
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - Steady::now()).count();
    if (left <= 0) return 0;
    timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
    pollfd p{fd, events, 0};
    const int rc = ::ppoll(&p, 1, &ts, nullptr);
    if (rc < 0 && errno == EINTR) continue;
    return rc;
  }
}

std::string errno_text(int e) { return std::strerror(e); }

class TcpTransport final : public ByteTransport {
 public:
  ~TcpTransport() override { close(); }

  Status connect(const std::string& host, int port, double timeout_s) override {
    close();
    const std::string where = host + ":" + std::to_string(port);
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    // (getaddrinfo can block on DNS; numeric addresses, the usual for an interrogator, do not.)
    const int gai = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &found);
    if (gai != 0 || found == nullptr) return Status::failure(where + ": cannot resolve host: " + ::gai_strerror(gai));
    const auto deadline = steady_deadline_after(timeout_s);
    std::string last_error = "no address";
    for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
      const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
      if (fd < 0) {
        last_error = errno_text(errno);
        continue;
      }
      int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
      if (rc != 0 && errno == EINPROGRESS) {
        rc = wait_fd(fd, POLLOUT, deadline);
        if (rc == 0) {
          ::close(fd);
          ::freeaddrinfo(found);
          return Status::failure(where + ": connect timeout after " + std::to_string(timeout_s) + " s");
        }
        int err = 0;
        socklen_t len = sizeof err;
        if (rc < 0) err = errno;
        else ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        rc = err == 0 ? 0 : -1;
        errno = err;
      }
      if (rc != 0) {
        last_error = errno_text(errno);
        ::close(fd);
        continue;
      }
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      fd_ = fd;
      break;
    }
    ::freeaddrinfo(found);
    if (fd_ < 0) return Status::failure(where + ": cannot connect: " + last_error);
    return Status::success();
  }

  Status write_all(const std::uint8_t* data, std::size_t n, double timeout_s) override {
    if (fd_ < 0) return Status::failure("not connected");
    const auto deadline = steady_deadline_after(timeout_s);
    std::size_t done = 0;
    while (done < n) {
      const ssize_t w = ::send(fd_, data + done, n - done, MSG_NOSIGNAL);
      if (w > 0) {
        done += static_cast<std::size_t>(w);
        continue;
      }
      if (w < 0 && errno == EINTR) continue;
      if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const int rc = wait_fd(fd_, POLLOUT, deadline);
        if (rc == 0) return Status::failure("write timeout");
        if (rc < 0) return Status::failure("poll failed: " + errno_text(errno));
        continue;
      }
      const std::string why = w < 0 ? errno_text(errno) : "connection closed";
      close();
      return Status::failure("write failed: " + why);
    }
    return Status::success();
  }

  Result<std::size_t> read_some(std::uint8_t* buffer, std::size_t capacity, double timeout_s) override {
    using R = Result<std::size_t>;
    if (fd_ < 0) return R::failure("not connected");
    const auto deadline = steady_deadline_after(timeout_s);
    for (;;) {
      const ssize_t r = ::recv(fd_, buffer, capacity, 0);
      if (r > 0) return static_cast<std::size_t>(r);
      if (r == 0) {
        close();
        return R::failure("connection closed by the interrogator");
      }
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        const std::string why = errno_text(errno);
        close();
        return R::failure("read failed: " + why);
      }
      const int rc = wait_fd(fd_, POLLIN, deadline);
      if (rc == 0) return std::size_t{0};
      if (rc < 0) return R::failure("poll failed: " + errno_text(errno));
    }
  }

  void close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  bool connected() const override { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

}  // namespace

std::unique_ptr<ByteTransport> make_tcp_transport() { return std::make_unique<TcpTransport>(); }

}  // namespace palpation::hal

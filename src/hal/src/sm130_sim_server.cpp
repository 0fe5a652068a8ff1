// The simulated sm130 interrogator (hal/sm130_sim_server.h): one thread, poll() on the listening
// socket and the client, samples acquired on a fixed schedule from the steady clock.
#include <hal/sm130_sim_server.h>

#include <hal/session/session_format.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <mutex>
#include <thread>
#include <vector>

namespace palpation::hal {

FbgSampleSource fbg_source_from_rig(std::shared_ptr<const sim::SimRig> rig) {
  const double rate = rig->options().force_rate_hz;
  const auto loop = static_cast<std::uint64_t>(std::max<long long>(1, std::llround(rig->duration_s() * rate)));
  return [rig, loop](std::uint64_t serial) { return rig->force_sample(serial % loop).wavelength_nm; };
}

Result<FbgSampleSource> fbg_source_from_force_csv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Result<FbgSampleSource>::failure(path + ": cannot open");
  auto rows = std::make_shared<std::vector<std::array<double, 4>>>();
  constexpr std::size_t kMaxRows = 20'000'000;  // 5.5 h at 1 kHz
  auto scan = session::scan_force_csv(in, [&](const ForceSample& s, std::uint64_t, std::size_t) {
    for (double w : s.wavelength_nm)
      if (!std::isfinite(w) || w <= 0.0) return;
    if (rows->size() < kMaxRows) rows->push_back(s.wavelength_nm);
  });
  if (!scan) return Result<FbgSampleSource>::failure(path + ": " + scan.error());
  if (rows->empty()) return Result<FbgSampleSource>::failure(path + ": no row with four wavelengths");
  return FbgSampleSource([rows](std::uint64_t serial) { return (*rows)[serial % rows->size()]; });
}

struct Sm130SimServer::Impl {
  Sm130SimServerOptions o;
  FbgSampleSource source;
  int listen_fd = -1;
  int client_fd = -1;
  int port = 0;
  Steady::time_point t0;
  std::thread thread;
  std::atomic<bool> stop{false};

  std::mutex m;  // misbehaviour requests
  Steady::time_point stall_until{};
  bool drop = false;
  int truncated = 0, garbage = 0, wrong_channels = 0, bad_wavelength = 0;

  std::uint64_t next_serial = 0;  // oldest buffered sample
  std::atomic<std::uint64_t> replies{0}, conns{0}, overwritten{0};
  std::string inbox;

  std::uint64_t acquired(Steady::time_point now) const {
    if (now < t0) return 0;
    return static_cast<std::uint64_t>(std::floor(std::chrono::duration<double>(now - t0).count() * o.rate_hz)) + 1;
  }

  void close_client() {
    if (client_fd >= 0) ::close(client_fd);
    client_fd = -1;
    inbox.clear();
  }

  bool send_bytes(const std::vector<std::uint8_t>& bytes) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t w = ::send(client_fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
      if (w > 0) {
        done += static_cast<std::size_t>(w);
      } else if (w < 0 && errno == EINTR) {
        continue;
      } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        pollfd p{client_fd, POLLOUT, 0};
        if (::poll(&p, 1, 200) <= 0) return false;
      } else {
        return false;
      }
    }
    return true;
  }

  // Misbehaviour applies to replies with a fresh sample only (a repeat would not lose anything).
  std::vector<std::uint8_t> data_reply(std::uint64_t serial, bool fresh) {
    int mode = 0;  // 0 normal, 1 truncated, 2 garbage, 3 wrong channels, 4 bad wavelength
    if (fresh) {
      std::lock_guard<std::mutex> lock(m);
      if (truncated > 0) { --truncated; mode = 1; }
      else if (garbage > 0) { --garbage; mode = 2; }
      else if (wrong_channels > 0) { --wrong_channels; mode = 3; }
      else if (bad_wavelength > 0) { --bad_wavelength; mode = 4; }
    }
    const auto wl = source(serial);
    sm130::Header h;
    h.peaks_per_channel = o.peaks_per_channel;
    if (mode == 3) h.peaks_per_channel = {2, 1, 1, 0};
    h.serial = static_cast<std::uint32_t>(o.first_serial + serial);
    const double device_t = o.device_clock_start_s + static_cast<double>(serial) / o.rate_hz;
    const double whole = std::floor(device_t);
    h.timestamp_s = static_cast<std::uint32_t>(whole);
    h.timestamp_us = static_cast<std::uint32_t>(std::min(999'999.0, std::round((device_t - whole) * 1e6)));
    h.header_version = 1;
    h.granularity = o.granularity;
    const double g = static_cast<double>(o.granularity);
    h.start_wavelength_raw = static_cast<std::uint32_t>(std::llround(o.start_wavelength_nm * g));
    h.end_wavelength_raw = static_cast<std::uint32_t>(std::llround(o.end_wavelength_nm * g));
    const std::uint64_t newest = acquired(Steady::now());
    const std::uint64_t buffered = newest > next_serial ? newest - next_serial : 0;
    h.buffer_percent = static_cast<std::uint8_t>(std::min<std::uint64_t>(100, buffered * 100 / std::max<std::size_t>(1, o.buffer_capacity)));
    std::vector<std::uint32_t> peaks;
    for (double w : wl) {
      const double raw = std::clamp(std::round(w * g), 0.0, 4294967295.0);
      peaks.push_back(static_cast<std::uint32_t>(raw));
    }
    if (mode == 4) peaks[1] = 0xffffffffu;
    std::vector<std::uint8_t> payload = sm130::encode_data(h, peaks);
    if (mode == 1) payload.resize(60);
    if (mode != 2) return sm130::frame(payload);
    static const std::string junk = "\xff\xfe#garbage!\x01\x02 line noise ";
    std::vector<std::uint8_t> out(junk.begin(), junk.end());
    const auto framed = sm130::frame(payload);
    out.insert(out.end(), framed.begin(), framed.end());
    return out;
  }

  bool answer(const std::string& line) {
    std::string cmd = line;
    while (!cmd.empty() && (cmd.back() == '\r' || cmd.back() == ' ')) cmd.pop_back();
    const auto space = cmd.find(' ');
    const std::string name = cmd.substr(0, space);
    if (name == "#GET_DATA" || name == "#GET_UNBUFFERED_DATA") {
      const std::uint64_t n = acquired(Steady::now());  // serials 0..n-1 exist
      if (n == 0) return send_bytes(sm130::frame(std::string("no data yet\n")));
      if (n > o.buffer_capacity && next_serial < n - o.buffer_capacity) {
        overwritten += n - o.buffer_capacity - next_serial;
        next_serial = n - o.buffer_capacity;
      }
      std::uint64_t serial;
      bool fresh = true;
      if (name == "#GET_UNBUFFERED_DATA") {
        serial = n - 1;
        fresh = next_serial < n;
        next_serial = n;
      } else if (next_serial < n) {
        serial = next_serial++;
      } else {
        serial = n - 1;  // nothing new: the newest again
        fresh = false;
      }
      const auto bytes = data_reply(serial, fresh);
      ++replies;
      return send_bytes(bytes);
    }
    if (name == "#IDN?") return send_bytes(sm130::frame(o.identity + "\n"));
    if (name == "#GET_SN") return send_bytes(sm130::frame(std::string("SM130-SIM-0001\n")));
    return send_bytes(sm130::frame("ERROR: unknown command " + name.substr(0, 40) + "\n"));
  }

  void run() {
    char buf[4096];
    while (!stop.load()) {
      bool stalled, dropping;
      {
        std::lock_guard<std::mutex> lock(m);
        stalled = Steady::now() < stall_until;
        dropping = drop;
        drop = false;
      }
      if (dropping) close_client();
      pollfd fds[2];
      int nfds = 0;
      fds[nfds++] = {listen_fd, POLLIN, 0};
      if (client_fd >= 0 && !stalled) fds[nfds++] = {client_fd, POLLIN, 0};
      const int rc = ::poll(fds, static_cast<nfds_t>(nfds), stalled ? 2 : 5);
      if (rc < 0 && errno != EINTR) break;
      if (rc <= 0) continue;
      if (fds[0].revents & POLLIN) {
        const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd >= 0) {
          close_client();  // one client at a time: the newest wins (a reconnecting client)
          const int one = 1;
          ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          client_fd = fd;
          ++conns;
        }
      }
      if (nfds > 1 && client_fd >= 0 && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
        const ssize_t r = ::recv(client_fd, buf, sizeof buf, 0);
        if (r <= 0) {
          if (r == 0 || (errno != EAGAIN && errno != EINTR)) close_client();
          continue;
        }
        inbox.append(buf, static_cast<std::size_t>(r));
        if (inbox.size() > 65536) {  // no newline in 64 KiB: not a client of ours
          close_client();
          continue;
        }
        std::size_t nl;
        while (client_fd >= 0 && (nl = inbox.find('\n')) != std::string::npos) {
          const std::string line = inbox.substr(0, nl);
          inbox.erase(0, nl + 1);
          if (!answer(line)) close_client();
        }
      }
    }
    close_client();
  }
};

Sm130SimServer::Sm130SimServer() : impl_(std::make_unique<Impl>()) {}

Result<std::unique_ptr<Sm130SimServer>> Sm130SimServer::start(const Sm130SimServerOptions& options, FbgSampleSource source) {
  using R = Result<std::unique_ptr<Sm130SimServer>>;
  if (!source) return R::failure("sm130 simulator: no sample source");
  if (!(options.rate_hz > 0.0 && options.rate_hz <= 100'000.0)) return R::failure("sm130 simulator: rate must be in (0, 100000] Hz");
  if (options.port < 0 || options.port > 65535) return R::failure("sm130 simulator: port must be 0-65535");
  std::unique_ptr<Sm130SimServer> s(new Sm130SimServer());
  Impl& i = *s->impl_;
  i.o = options;
  i.o.buffer_capacity = std::max<std::size_t>(1, i.o.buffer_capacity);
  i.source = std::move(source);
  i.listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (i.listen_fd < 0) return R::failure(std::string("sm130 simulator: socket: ") + std::strerror(errno));
  const int one = 1;
  ::setsockopt(i.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(options.port));
  if (::inet_pton(AF_INET, options.bind_address.c_str(), &addr.sin_addr) != 1)
    return R::failure("sm130 simulator: bad bind address '" + options.bind_address + "'");
  if (::bind(i.listen_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(i.listen_fd, 4) != 0) {
    const std::string why = std::strerror(errno);
    ::close(i.listen_fd);
    i.listen_fd = -1;
    return R::failure("sm130 simulator: cannot listen on " + options.bind_address + ":" + std::to_string(options.port) + ": " + why);
  }
  socklen_t len = sizeof addr;
  ::getsockname(i.listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
  i.port = ntohs(addr.sin_port);
  i.t0 = Steady::now();
  i.thread = std::thread([&i] {
    try {
      i.run();
    } catch (...) {
      i.close_client();
    }
  });
  return s;
}

Sm130SimServer::~Sm130SimServer() { stop(); }

int Sm130SimServer::port() const { return impl_->port; }

void Sm130SimServer::stop() {
  impl_->stop = true;
  if (impl_->thread.joinable()) impl_->thread.join();
  if (impl_->listen_fd >= 0) ::close(impl_->listen_fd);
  impl_->listen_fd = -1;
}

void Sm130SimServer::stall(double seconds) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->stall_until = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(std::max(0.0, seconds)));
}
void Sm130SimServer::drop_connection() {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->drop = true;
}
void Sm130SimServer::send_truncated(int n) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->truncated += std::max(0, n);
}
void Sm130SimServer::send_garbage(int n) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->garbage += std::max(0, n);
}
void Sm130SimServer::send_wrong_channels(int n) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->wrong_channels += std::max(0, n);
}
void Sm130SimServer::send_bad_wavelength(int n) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->bad_wavelength += std::max(0, n);
}

Sm130SimServer::Steady::time_point Sm130SimServer::acquisition_time(std::uint64_t serial) const {
  return impl_->t0 + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(static_cast<double>(serial) / impl_->o.rate_hz));
}
std::uint64_t Sm130SimServer::samples_acquired() const { return impl_->acquired(Steady::now()); }
std::uint64_t Sm130SimServer::replies_sent() const { return impl_->replies.load(); }
std::uint64_t Sm130SimServer::connections() const { return impl_->conns.load(); }
std::uint64_t Sm130SimServer::samples_overwritten() const { return impl_->overwritten.load(); }

}  // namespace palpation::hal

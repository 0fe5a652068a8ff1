// The real V4L2 seam: the Linux system calls, errno captured right after each call.
#include <hal/v4l2_syscalls.h>

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdlib>
#include <ctime>

namespace palpation::hal {
namespace {

SysResult from(long rc) {
  SysResult r;
  r.value = rc;
  if (rc < 0) r.err = errno;  // read at once, on the calling thread
  return r;
}

class LinuxV4l2Syscalls final : public V4l2Syscalls {
 public:
  SysResult open(const std::string& path, int flags) override { return from(::open(path.c_str(), flags | O_CLOEXEC)); }
  SysResult close(int fd) override { return from(::close(fd)); }
  SysResult ioctl(int fd, unsigned long request, void* arg) override { return from(::ioctl(fd, request, arg)); }
  SysResult mmap(int fd, std::size_t length, std::int64_t offset, void** address) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, static_cast<off_t>(offset));
    SysResult r;
    if (p == MAP_FAILED) {
      r.err = errno;
      r.value = -1;
      *address = nullptr;
    } else {
      *address = p;
    }
    return r;
  }
  SysResult munmap(void* address, std::size_t length) override { return from(::munmap(address, length)); }
  SysResult poll(int fd, short events, int timeout_ms, short* revents) override {
    pollfd p{fd, events, 0};
    SysResult r = from(::poll(&p, 1, timeout_ms));
    *revents = p.revents;
    return r;
  }
  std::vector<std::string> list_dir(const std::string& dir) override {
    std::vector<std::string> names;
    DIR* d = ::opendir(dir.c_str());
    if (!d) return names;
    while (dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n != "." && n != "..") names.push_back(n);
    }
    ::closedir(d);
    return names;
  }
  std::string resolve(const std::string& path) override {
    char buf[PATH_MAX];
    return ::realpath(path.c_str(), buf) ? std::string(buf) : std::string();
  }
  double monotonic_now_s() override {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
};

}  // namespace

std::shared_ptr<V4l2Syscalls> linux_v4l2_syscalls() {
  static const auto instance = std::make_shared<LinuxV4l2Syscalls>();
  return instance;
}

}  // namespace palpation::hal

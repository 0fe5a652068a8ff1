#pragma once
// The narrow seam between the V4L2 camera backend (hal/v4l2_camera.h) and the kernel: the six
// system calls a V4L2 capture client makes (open, close, ioctl, mmap, munmap, poll), the two
// directory look-ups device discovery needs (/dev/video*, the /dev/v4l/by-id links), and the clock
// the driver stamps its buffers with (CLOCK_MONOTONIC). Every call returns its errno explicitly in
// SysResult (never through the global errno, which another thread could overwrite between the
// call and the check). The real one is linux_v4l2_syscalls(); the tests and the `v4l2-emulator:`
// device put a kernel-like emulator behind it (hal/v4l2_emulator.h). select() is not part of the
// seam: poll() does the same job for one descriptor.
//
// Thread safety: an implementation may be shared by several cameras on several threads; each
// descriptor is used by one thread at a time.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace palpation::hal {

struct SysResult {
  long value = 0;  // the call's return value (a descriptor, a count, 0); -1 on failure
  int err = 0;     // errno of a failed call, 0 on success
  bool ok() const { return err == 0; }
};

class V4l2Syscalls {
 public:
  virtual ~V4l2Syscalls() = default;
  virtual SysResult open(const std::string& path, int flags) = 0;
  virtual SysResult close(int fd) = 0;
  // request: a VIDIOC_* code from <linux/videodev2.h>; arg: the structure it takes.
  virtual SysResult ioctl(int fd, unsigned long request, void* arg) = 0;
  // Maps `length` bytes of the buffer at `offset` (as VIDIOC_QUERYBUF gave it) read/write, shared.
  virtual SysResult mmap(int fd, std::size_t length, std::int64_t offset, void** address) = 0;
  virtual SysResult munmap(void* address, std::size_t length) = 0;
  // poll() on one descriptor: value = 1 and *revents set when ready, 0 on timeout.
  virtual SysResult poll(int fd, short events, int timeout_ms, short* revents) = 0;
  // Names in a directory (no "." or ".."); empty when it does not exist.
  virtual std::vector<std::string> list_dir(const std::string& dir) = 0;
  // Where a path leads after following links (realpath); empty when it does not exist.
  virtual std::string resolve(const std::string& path) = 0;
  // The clock of the buffers' timestamps (CLOCK_MONOTONIC on Linux), in seconds.
  virtual double monotonic_now_s() = 0;
};

// The real system calls (and CLOCK_MONOTONIC).
std::shared_ptr<V4l2Syscalls> linux_v4l2_syscalls();

}  // namespace palpation::hal

#pragma once
// Helpers shared by the V4L2 camera and discovery (private to hal).
#include <hal/v4l2_camera.h>

#include <linux/videodev2.h>

#include <cerrno>
#include <string>

namespace palpation::hal::v4l2 {

std::string text_of(const unsigned char* s, std::size_t n);
std::string errno_text(int e);  // "ENODEV"
// ioctl retried on EINTR (counted in *retries when given).
SysResult xioctl(V4l2Syscalls& sys, int fd, unsigned long request, void* arg, std::int64_t* retries = nullptr);
std::vector<V4l2Format> enumerate_formats(V4l2Syscalls& sys, int fd);
std::uint32_t device_caps(const v4l2_capability& cap);
// by-id / by-path links (and the serial) of the node at real_path.
void find_links(V4l2Syscalls& sys, const std::string& real_path, V4l2DeviceInfo& info);

}  // namespace palpation::hal::v4l2

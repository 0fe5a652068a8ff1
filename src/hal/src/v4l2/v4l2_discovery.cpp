// Device discovery through the V4L2 seam: /dev/video* nodes, their /dev/v4l/by-id and by-path
// links, VIDIOC_QUERYCAP and the formats with their sizes and rates.
#include <hal/v4l2_camera.h>

#include "v4l2_util.h"

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cctype>

namespace palpation::hal {

std::string fourcc_text(std::uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xff);
    s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string serial_from_by_id(const std::string& link) {
  std::string n = link.substr(link.rfind('/') == std::string::npos ? 0 : link.rfind('/') + 1);
  const auto tail = n.rfind("-video-index");
  if (tail == std::string::npos) return {};
  n = n.substr(0, tail);
  const auto us = n.rfind('_');
  if (us == std::string::npos || us + 1 >= n.size()) return {};
  return n.substr(us + 1);
}

namespace v4l2 {

std::string text_of(const unsigned char* s, std::size_t n) {
  std::size_t len = 0;
  while (len < n && s[len] != 0) ++len;
  return std::string(reinterpret_cast<const char*>(s), len);
}

std::string errno_text(int e) {
  switch (e) {
    case ENOENT: return "ENOENT";
    case ENODEV: return "ENODEV";
    case ENXIO: return "ENXIO";
    case EIO: return "EIO";
    case EBUSY: return "EBUSY";
    case EINVAL: return "EINVAL";
    case EAGAIN: return "EAGAIN";
    case EINTR: return "EINTR";
    case ENOSPC: return "ENOSPC";
    case ENOTTY: return "ENOTTY";
    case EACCES: return "EACCES";
    case EPERM: return "EPERM";
    case ENOMEM: return "ENOMEM";
    case EPIPE: return "EPIPE";
    case EFAULT: return "EFAULT";
    default: return "errno " + std::to_string(e);
  }
}

SysResult xioctl(V4l2Syscalls& sys, int fd, unsigned long request, void* arg, std::int64_t* retries) {
  SysResult r;
  for (int i = 0; i < 1000; ++i) {
    r = sys.ioctl(fd, request, arg);
    if (r.err != EINTR) return r;
    if (retries) ++*retries;
  }
  return r;
}

std::vector<V4l2Format> enumerate_formats(V4l2Syscalls& sys, int fd) {
  std::vector<V4l2Format> out;
  for (std::uint32_t i = 0; i < 64; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (!xioctl(sys, fd, VIDIOC_ENUM_FMT, &d).ok()) break;
    V4l2Format f;
    f.fourcc = d.pixelformat;
    f.description = text_of(d.description, sizeof d.description);
    f.compressed = (d.flags & V4L2_FMT_FLAG_COMPRESSED) != 0;
    for (std::uint32_t j = 0; j < 256; ++j) {
      v4l2_frmsizeenum s{};
      s.index = j;
      s.pixel_format = d.pixelformat;
      if (!xioctl(sys, fd, VIDIOC_ENUM_FRAMESIZES, &s).ok()) break;
      V4l2FrameSize fs;
      if (s.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        fs.width = static_cast<int>(s.discrete.width);
        fs.height = static_cast<int>(s.discrete.height);
      } else {  // stepwise / continuous: the largest stands for the range
        fs.width = static_cast<int>(s.stepwise.max_width);
        fs.height = static_cast<int>(s.stepwise.max_height);
      }
      for (std::uint32_t k = 0; k < 64; ++k) {
        v4l2_frmivalenum iv{};
        iv.index = k;
        iv.pixel_format = d.pixelformat;
        iv.width = static_cast<std::uint32_t>(fs.width);
        iv.height = static_cast<std::uint32_t>(fs.height);
        if (!xioctl(sys, fd, VIDIOC_ENUM_FRAMEINTERVALS, &iv).ok()) break;
        const v4l2_fract fr = iv.type == V4L2_FRMIVAL_TYPE_DISCRETE ? iv.discrete : iv.stepwise.min;
        if (fr.numerator > 0) fs.fps.push_back(static_cast<double>(fr.denominator) / fr.numerator);
        if (iv.type != V4L2_FRMIVAL_TYPE_DISCRETE) break;
      }
      std::sort(fs.fps.begin(), fs.fps.end(), [](double a, double b) { return a > b; });
      f.sizes.push_back(fs);
      if (s.type != V4L2_FRMSIZE_TYPE_DISCRETE) break;
    }
    out.push_back(f);
  }
  return out;
}

std::uint32_t device_caps(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

void find_links(V4l2Syscalls& sys, const std::string& real_path, V4l2DeviceInfo& info) {
  for (const char* dir : {"/dev/v4l/by-id", "/dev/v4l/by-path"}) {
    auto names = sys.list_dir(dir);
    std::sort(names.begin(), names.end());
    for (const auto& n : names) {
      const std::string link = std::string(dir) + "/" + n;
      if (sys.resolve(link) != real_path) continue;
      if (std::string(dir) == "/dev/v4l/by-id") {
        info.by_id = link;
        info.serial = serial_from_by_id(n);
      } else {
        info.by_path = link;
      }
      break;
    }
  }
}

}  // namespace v4l2

V4l2Listing list_v4l2_devices(V4l2Syscalls& sys) {
  V4l2Listing out;
  auto names = sys.list_dir("/dev");
  std::vector<std::pair<int, std::string>> nodes;
  for (const auto& n : names) {
    if (n.rfind("video", 0) != 0 || n.size() == 5) continue;
    const std::string num = n.substr(5);
    if (!std::all_of(num.begin(), num.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) continue;
    nodes.emplace_back(std::stoi(num), "/dev/" + n);
  }
  std::sort(nodes.begin(), nodes.end());
  for (const auto& node : nodes) {
    const std::string& path = node.second;
    const SysResult fd = sys.open(path, O_RDWR | O_NONBLOCK);
    if (!fd.ok()) {
      out.skipped.emplace_back(path, "cannot open: " + v4l2::errno_text(fd.err) +
                                         (fd.err == EACCES ? " (not in the 'video' group?)" : ""));
      continue;
    }
    const int f = static_cast<int>(fd.value);
    v4l2_capability cap{};
    if (!v4l2::xioctl(sys, f, VIDIOC_QUERYCAP, &cap).ok()) {
      out.skipped.emplace_back(path, "not a V4L2 device (VIDIOC_QUERYCAP failed)");
      sys.close(f);
      continue;
    }
    const std::uint32_t caps = v4l2::device_caps(cap);
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
      out.skipped.emplace_back(path, (caps & V4L2_CAP_META_CAPTURE) ? "metadata node, not video capture"
                                                                     : "not a video capture device");
      sys.close(f);
      continue;
    }
    if (!(caps & V4L2_CAP_STREAMING)) {
      out.skipped.emplace_back(path, "no streaming I/O (mmap)");
      sys.close(f);
      continue;
    }
    V4l2DeviceInfo info;
    info.path = path;
    info.card = v4l2::text_of(cap.card, sizeof cap.card);
    info.bus = v4l2::text_of(cap.bus_info, sizeof cap.bus_info);
    info.driver = v4l2::text_of(cap.driver, sizeof cap.driver);
    info.formats = v4l2::enumerate_formats(sys, f);
    sys.close(f);
    const std::string real = sys.resolve(path);
    v4l2::find_links(sys, real.empty() ? path : real, info);
    out.devices.push_back(std::move(info));
  }
  return out;
}

}  // namespace palpation::hal

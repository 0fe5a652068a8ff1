#include "pipeline/device_options.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <locale>
#include <sstream>

namespace palpation::pipeline {

std::vector<OptionSpec> device_option_specs(const std::string& left, const std::string& right) {
  return {
      {left, "NAME", "left camera: sim (default), a V4L2 device (/dev/videoN, /dev/v4l/by-id/..., v4l2:serial=S), "
                     "v4l2-emulator:[OPTIONS], or a session folder (palpation devices lists the V4L2 devices)"},
      {right, "NAME", "right camera: as the left one"},
      {"force", "NAME", "force sensor: sim (default), sm130://HOST[:PORT], usb:VID:PID[,bus=N,address=N,serial=S], imon-emulator:[OPTIONS], a session folder, or none"},
      {"force-calib", "FILE", "FBG calibration (palpation force-calibrate --out) for an sm130 interrogator; without it: wavelengths only"},
      {left + "-latency-ms", "MS", "fixed latency of the left camera: its frame times are moved back by MS (default 0; "
                                    "-1000..1000)"},
      {right + "-latency-ms", "MS", "fixed latency of the right camera (as the left one)"},
      {"force-latency-ms", "MS", "fixed latency of the force sensor: its sample times are moved back by MS (default 0; "
                                 "palpation time-calibrate measures the camera-to-force offset)"},
      {"scenario", "NAME", "simulated rig scenario: phantom (default), lung, stage"},
      {"tumor", "SHAPE", "phantom inclusion: oval (default), arbitrary, multi, none"},
      {"seed", "N", "simulated rig seed, 0 .. 2^63-1 (default 1)"},
      {"sim-seconds", "S", "length of the simulated run before it loops (default 30)"},
      {"target-force", "N", "target force in N (default 8): the operator's aim and the cue"},
  };
}

Result<acquisition::DeviceSelection> parse_device_selection(const Args& args, const std::string& left,
                                                            const std::string& right) {
  using R = Result<acquisition::DeviceSelection>;
  acquisition::DeviceSelection d;
  d.camera_left = args.get_or(left, "sim");
  d.camera_right = args.get_or(right, "sim");
  d.force = args.get_or("force", "sim");
  d.force_calib = args.get_or("force-calib", "");
  double* latency[] = {&d.latency_left_s, &d.latency_right_s, &d.latency_force_s};
  const std::string latency_option[] = {left + "-latency-ms", right + "-latency-ms", "force-latency-ms"};
  for (int i = 0; i < 3; ++i) {
    auto ms = args.get_double(latency_option[i], 0.0, -1000.0, 1000.0);
    if (!ms) return R::failure(ms.error());
    *latency[i] = *ms / 1000.0;
  }
  auto scenario = hal::sim::parse_scenario(args.get_or("scenario", "phantom"));
  if (!scenario) return R::failure("--scenario: " + scenario.error());
  d.sim.scenario = *scenario;
  auto tumor = hal::sim::parse_tumor(args.get_or("tumor", "oval"));
  if (!tumor) return R::failure("--tumor: " + tumor.error());
  d.sim.tumor = *tumor;
  auto seed = args.get_int("seed", 1, 0, kMaxSeed);
  if (!seed) return R::failure(seed.error());
  d.sim.seed = static_cast<std::uint64_t>(*seed);
  auto seconds = args.get_double("sim-seconds", 30.0, 1.0, 3600.0);
  if (!seconds) return R::failure(seconds.error());
  d.sim.seconds = *seconds;
  d.sim.fps = 1.0 / 0.030;
  auto target = args.get_double("target-force", 8.0, 0.5, 30.0);
  if (!target) return R::failure(target.error());
  d.sim.target_force_n = *target;
  return d;
}

}  // namespace palpation::pipeline

namespace palpation::pipeline {
namespace {

std::string rate_text(double fps) {
  std::ostringstream os;
  os.imbue(std::locale::classic());
  os << (std::abs(fps - std::round(fps)) < 1e-3 ? std::round(fps) : std::round(fps * 100.0) / 100.0);
  return os.str();
}

}  // namespace

std::string camera_name_for(const hal::V4l2DeviceInfo& d) {
  if (!d.serial.empty()) return "v4l2:serial=" + d.serial;
  if (!d.by_id.empty()) return d.by_id;
  return d.path;
}

std::string v4l2_listing_text(const hal::V4l2Listing& l) {
  std::ostringstream os;
  os.imbue(std::locale::classic());
  if (l.devices.empty()) {
    os << "no video capture devices found";
    if (l.skipped.empty()) os << " (no /dev/video* node on this machine)";
    os << "\n";
  } else {
    os << l.devices.size() << " video capture device" << (l.devices.size() == 1 ? "" : "s") << ":\n";
  }
  for (const auto& d : l.devices) {
    os << d.path << "\n";
    if (!d.by_id.empty()) os << "  by-id:   " << d.by_id << "\n";
    if (!d.by_path.empty()) os << "  by-path: " << d.by_path << "\n";
    os << "  card: " << d.card << "   bus: " << d.bus << "   driver: " << d.driver;
    if (!d.serial.empty()) os << "   serial: " << d.serial;
    os << "\n";
    for (const auto& f : d.formats) {
      os << "  " << hal::fourcc_text(f.fourcc) << " (" << f.description << (f.compressed ? ", compressed" : "") << "):";
      if (f.sizes.empty()) os << " sizes not enumerated";
      bool first = true;
      for (const auto& s : f.sizes) {
        os << (first ? " " : ", ") << s.width << "x" << s.height;
        first = false;
        if (!s.fps.empty()) {
          os << " @ ";
          for (std::size_t i = 0; i < s.fps.size(); ++i) os << (i ? "/" : "") << rate_text(s.fps[i]);
          os << " Hz";
        }
      }
      os << "\n";
    }
    os << "  name it: " << camera_name_for(d) << "\n";
  }
  for (const auto& [path, why] : l.skipped) os << "skipped " << path << ": " << why << "\n";
  return os.str();
}

std::string v4l2_listing_json(const hal::V4l2Listing& l) {
  nlohmann::json j;
  j["video_capture_devices"] = nlohmann::json::array();
  for (const auto& d : l.devices) {
    nlohmann::json dj;
    dj["path"] = d.path;
    dj["by_id"] = d.by_id.empty() ? nlohmann::json() : nlohmann::json(d.by_id);
    dj["by_path"] = d.by_path.empty() ? nlohmann::json() : nlohmann::json(d.by_path);
    dj["serial"] = d.serial.empty() ? nlohmann::json() : nlohmann::json(d.serial);
    dj["card"] = d.card;
    dj["bus"] = d.bus;
    dj["driver"] = d.driver;
    dj["name"] = camera_name_for(d);
    dj["formats"] = nlohmann::json::array();
    for (const auto& f : d.formats) {
      nlohmann::json fj;
      fj["fourcc"] = hal::fourcc_text(f.fourcc);
      fj["description"] = f.description;
      fj["compressed"] = f.compressed;
      fj["sizes"] = nlohmann::json::array();
      for (const auto& s : f.sizes) fj["sizes"].push_back({{"width", s.width}, {"height", s.height}, {"fps", s.fps}});
      dj["formats"].push_back(fj);
    }
    j["video_capture_devices"].push_back(dj);
  }
  j["skipped"] = nlohmann::json::array();
  for (const auto& [path, why] : l.skipped) j["skipped"].push_back({{"path", path}, {"reason", why}});
  return j.dump(2) + "\n";
}

}  // namespace palpation::pipeline

#include <acquisition/device_factory.h>

#include <acquisition/device_latency.h>

#include <hal/force_calibration.h>
#include <hal/imon_emulator.h>
#include <hal/imon_sensor.h>
#include <hal/sim/sim_devices.h>
#include <hal/sm130_sensor.h>
#include <hal/v4l2_camera.h>
#include <hal/v4l2_emulator.h>

#include <linux/videodev2.h>
#if __has_include(<hal/replay.h>)
#include <hal/replay.h>
#define PALPATION_HAVE_REPLAY 1
#endif

#include <QDir>
#include <QFileInfo>

#include <algorithm>
#include <locale>
#include <cctype>
#include <sstream>

namespace palpation::acquisition {
namespace {

bool is_directory(const std::string& path) { return QFileInfo(QString::fromStdString(path)).isDir(); }

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

Result<std::uint16_t> parse_hex16(const std::string& text, const std::string& what, const std::string& name) {
  if (text.empty() || text.size() > 4) return Error{"force device '" + name + "': " + what + " must be 1-4 hex digits"};
  for (char c : text)
    if (!std::isxdigit(static_cast<unsigned char>(c)))
      return Error{"force device '" + name + "': " + what + " '" + text + "' is not hexadecimal"};
  return static_cast<std::uint16_t>(std::stoul(text, nullptr, 16));
}

Result<DeviceName> parse_sm130(const std::string& name) {
  DeviceName d;
  d.kind = DeviceKind::Sm130;
  d.text = name;
  std::string rest = name.substr(std::string("sm130://").size());
  if (rest.empty()) return Error{"force device '" + name + "': missing host (sm130://HOST[:PORT])"};
  const auto colon = rest.rfind(':');
  if (colon != std::string::npos) {
    const std::string port = rest.substr(colon + 1);
    bool digits = !port.empty() && port.size() <= 5;
    for (char c : port) digits = digits && std::isdigit(static_cast<unsigned char>(c));
    const int p = digits ? std::stoi(port) : 0;
    if (p < 1 || p > 65535) return Error{"force device '" + name + "': port '" + port + "' is not 1-65535"};
    d.port = p;
    rest = rest.substr(0, colon);
  }
  if (rest.empty()) return Error{"force device '" + name + "': missing host (sm130://HOST[:PORT])"};
  d.host = rest;
  return d;
}

Result<int> parse_small_int(const std::string& text, const std::string& what, const std::string& name, int max) {
  bool digits = !text.empty() && text.size() <= 3;
  for (char c : text) digits = digits && std::isdigit(static_cast<unsigned char>(c));
  const int v = digits ? std::stoi(text) : -1;
  if (v < 0 || v > max) return Error{"force device '" + name + "': " + what + " '" + text + "' is not 0-" + std::to_string(max)};
  return v;
}

// usb:VID:PID[,bus=N,address=N,serial=S]
Result<DeviceName> parse_usb(const std::string& name) {
  std::string rest = name.substr(4);
  std::string options;
  if (const auto comma = rest.find(','); comma != std::string::npos) {
    options = rest.substr(comma + 1);
    rest = rest.substr(0, comma);
  }
  const auto colon = rest.find(':');
  if (colon == std::string::npos) return Error{"force device '" + name + "': expected usb:VID:PID (hex)"};
  auto vid = parse_hex16(rest.substr(0, colon), "VID", name);
  if (!vid) return Error{vid.error()};
  auto pid = parse_hex16(rest.substr(colon + 1), "PID", name);
  if (!pid) return Error{pid.error()};
  DeviceName d;
  d.kind = DeviceKind::Usb;
  d.text = name;
  d.vid = *vid;
  d.pid = *pid;
  std::size_t a = 0;
  while (a < options.size()) {
    auto c = options.find(',', a);
    if (c == std::string::npos) c = options.size();
    const std::string item = options.substr(a, c - a);
    a = c + 1;
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq), value = eq == std::string::npos ? "" : item.substr(eq + 1);
    if (key == "bus" || key == "address") {
      auto v = parse_small_int(value, key, name, key == "bus" ? 255 : 127);
      if (!v) return Error{v.error()};
      (key == "bus" ? d.usb_bus : d.usb_address) = *v;
    } else if (key == "serial" && !value.empty()) {
      d.usb_serial = value;
    } else {
      return Error{"force device '" + name + "': unknown option '" + item + "' (bus=N,address=N,serial=S)"};
    }
  }
  if ((d.usb_bus < 0) != (d.usb_address < 0))
    return Error{"force device '" + name + "': give bus= and address= together"};
  return d;
}

Result<DeviceName> parse_imon_emulator(const std::string& name) {
  DeviceName d;
  d.kind = DeviceKind::ImonEmulator;
  d.text = name;
  d.options = name.substr(std::string("imon-emulator:").size());
  if (auto o = hal::parse_imon_emulator_options(d.options); !o) return Error{"force device '" + name + "': " + o.error()};
  return d;
}

// --force-calib for an interrogator: loads the calibration into `cal` (calibrated = true), or
// leaves it (wavelengths only) when none was given.
Status apply_force_calib(const DeviceSelection& sel, hal::FbgCalibration& cal, bool& calibrated) {
  if (sel.force_calib.empty()) return Status::success();
  auto loaded = hal::load_fbg_calibration(sel.force_calib);
  if (!loaded) return Status::failure("--force-calib " + loaded.error());
  cal = *loaded;
  calibrated = true;
  return Status::success();
}

// An I-MON spectrometer on the real USB (usb:) or the emulator (imon-emulator:).
Result<std::unique_ptr<hal::ForceSensor>> make_imon_sensor(const DeviceName& force, const DeviceSelection& sel,
                                                           std::shared_ptr<const Clock> clock, std::string& text) {
  hal::ImonOptions o;
  o.name = force.text;
  o.safety_max_n = 12.0;
  if (Status st = apply_force_calib(sel, o.calibration, o.calibrated); !st) return Error{st.error()};
  hal::FtdiPortOptions p;
  std::shared_ptr<hal::UsbBackend> backend;
  if (force.kind == DeviceKind::ImonEmulator) {
    auto eo = hal::parse_imon_emulator_options(force.options);
    if (!eo) return Error{"force device '" + force.text + "': " + eo.error()};
    o.nominal_rate_hz = eo->rate_hz;
    p.selector.vid = eo->vid;
    p.selector.pid = eo->pid;
    backend = hal::ImonEmulator::create(*eo);
    text = "I-MON emulator";
  } else {
    p.selector.vid = force.vid;
    p.selector.pid = force.pid;
    if (force.usb_bus >= 0) {
      p.selector.bus = force.usb_bus;
      p.selector.address = force.usb_address;
    }
    p.selector.serial = force.usb_serial;
    backend = hal::make_libusb_backend();
    text = "I-MON USB spectrometer " + hal::usb_id_text(force.vid, force.pid);
  }
  text += o.calibrated ? " (calibration " + sel.force_calib + ")" : " (no --force-calib: wavelengths only)";
  auto port = std::make_unique<hal::FtdiSerialPort>(std::move(backend), p);
  return std::unique_ptr<hal::ForceSensor>(std::make_unique<hal::ImonForceSensor>(o, std::move(clock), std::move(port)));
}

// `v4l2:card=TEXT,bus=TEXT,serial=TEXT,path=PATH,size=WxH,fps=N,format=YUYV|BGR3|RGB3|MJPG`.
Result<DeviceName> parse_v4l2_match(const std::string& name) {
  DeviceName d;
  d.kind = DeviceKind::V4l2;
  d.text = name;
  d.v4l2.name = name;
  const std::string keys = " (v4l2:card=TEXT,bus=TEXT,serial=TEXT,path=PATH,size=WxH,fps=N,format=YUYV|BGR3|RGB3|MJPG)";
  std::string rest = name.substr(5);
  if (rest.empty()) return Error{"camera '" + name + "': give card=, bus=, serial= or path=" + keys};
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string item = rest.substr(0, comma);
    rest = comma == std::string::npos ? std::string() : rest.substr(comma + 1);
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      return Error{"camera '" + name + "': '" + item + "' is not KEY=VALUE" + keys};
    const std::string k = item.substr(0, eq), v = item.substr(eq + 1);
    if (k == "card") d.v4l2.match_card = v;
    else if (k == "bus") d.v4l2.match_bus = v;
    else if (k == "serial") d.v4l2.match_serial = v;
    else if (k == "path") d.v4l2.path = v;
    else if (k == "size") {
      const auto x = v.find('x');
      const bool digits = x != std::string::npos && x > 0 && x + 1 < v.size() && x <= 5 && v.size() - x <= 6 &&
                          std::all_of(v.begin(), v.end(), [&](char c) { return c == 'x' || std::isdigit(static_cast<unsigned char>(c)); });
      if (!digits) return Error{"camera '" + name + "': size=" + v + ": expected WxH"};
      d.v4l2.width = std::stoi(v.substr(0, x));
      d.v4l2.height = std::stoi(v.substr(x + 1));
    } else if (k == "fps") {
      const bool digits = v.size() <= 3 && std::all_of(v.begin(), v.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
      if (!digits || std::stoi(v) < 1) return Error{"camera '" + name + "': fps=" + v + ": expected a rate in Hz (1-999)"};
      d.v4l2.fps = std::stoi(v);
    } else if (k == "format") {
      if (v == "YUYV") d.v4l2.fourcc = V4L2_PIX_FMT_YUYV;
      else if (v == "BGR3") d.v4l2.fourcc = V4L2_PIX_FMT_BGR24;
      else if (v == "RGB3") d.v4l2.fourcc = V4L2_PIX_FMT_RGB24;
      else if (v == "MJPG") d.v4l2.fourcc = V4L2_PIX_FMT_MJPEG;
      else return Error{"camera '" + name + "': format=" + v + ": use YUYV, BGR3, RGB3 or MJPG"};
    } else {
      return Error{"camera '" + name + "': unknown key '" + k + "'" + keys};
    }
  }
  if (d.v4l2.path.empty() && d.v4l2.match_card.empty() && d.v4l2.match_bus.empty() && d.v4l2.match_serial.empty())
    return Error{"camera '" + name + "': give card=, bus=, serial= or path=" + keys};
  d.path = d.v4l2.path;
  return d;
}


}  // namespace

Result<DeviceName> parse_camera_name(const std::string& name, int ordinal) {
  DeviceName d;
  d.text = name;
  if (name == "sim") return d;
  if (starts_with(name, "/dev/")) {
    d.kind = DeviceKind::V4l2;
    d.path = name;
    d.v4l2.path = name;
    d.v4l2.name = name;
    return d;
  }
  if (starts_with(name, "v4l2:")) return parse_v4l2_match(name);
  if (starts_with(name, hal::kV4l2EmulatorPrefix)) {
    auto e = hal::parse_v4l2_emulator_name(name, ordinal);
    if (!e) return Error{e.error()};
    d.kind = DeviceKind::V4l2Emulator;
    d.v4l2 = e->camera;
    d.emulated = e->grabber;
    return d;
  }
  if (is_directory(name)) {
    d.kind = DeviceKind::Session;
    d.path = name;
    return d;
  }
  return Error{"camera '" + name +
               "': unknown device (expected sim, a V4L2 path like /dev/video0, v4l2:serial=..., v4l2-emulator:..., or a "
               "session folder)"};
}

Result<DeviceName> parse_force_name(const std::string& name) {
  DeviceName d;
  d.text = name;
  if (name == "sim") return d;
  if (starts_with(name, "sm130://")) return parse_sm130(name);
  if (starts_with(name, "usb:")) return parse_usb(name);
  if (starts_with(name, "imon-emulator:")) return parse_imon_emulator(name);
  if (is_directory(name)) {
    d.kind = DeviceKind::Session;
    d.path = name;
    return d;
  }
  return Error{"force device '" + name +
               "': unknown device (expected sim, sm130://HOST[:PORT], usb:VID:PID, imon-emulator:, a session folder, or none)"};
}

namespace {

Result<RigDevices> make_named_devices(const DeviceSelection& sel, std::shared_ptr<const Clock> clock) {
  auto left = parse_camera_name(sel.camera_left, 0);
  if (!left) return Error{left.error()};
  auto right = parse_camera_name(sel.camera_right, 1);
  if (!right) return Error{right.error()};
  const bool with_force = sel.force != "none";
  DeviceName force;
  if (with_force) {
    auto f = parse_force_name(sel.force);
    if (!f) return Error{f.error()};
    force = *f;
  }

  const bool is_interrogator = with_force && (force.kind == DeviceKind::Sm130 || force.kind == DeviceKind::Usb ||
                                          force.kind == DeviceKind::ImonEmulator);
  if (!sel.force_calib.empty() && !is_interrogator)
    return Error{"--force-calib " + sel.force_calib + ": applies to an interrogator (sm130://HOST[:PORT], usb:VID:PID, "
                 "imon-emulator:); the simulated rig and a replay carry their own force"};
  std::unique_ptr<hal::ForceSensor> interrogator;
  std::string interrogator_text;
  if (with_force && force.kind == DeviceKind::Sm130) {
    hal::Sm130Options o;
    o.host = force.host;
    o.port = force.port;
    o.safety_max_n = 12.0;
    if (Status st = apply_force_calib(sel, o.calibration, o.calibrated); !st) return Error{st.error()};
    interrogator_text = "sm130 interrogator " + force.host + ":" + std::to_string(force.port) +
                        (o.calibrated ? " (calibration " + sel.force_calib + ")" : " (no --force-calib: wavelengths only)");
    interrogator = std::make_unique<hal::Sm130ForceSensor>(o, clock);
  }
  if (with_force && (force.kind == DeviceKind::Usb || force.kind == DeviceKind::ImonEmulator)) {
    auto imon = make_imon_sensor(force, sel, clock, interrogator_text);
    if (!imon) return Error{imon.error()};
    interrogator = std::move(*imon);
  }

  const bool any_session = left->kind == DeviceKind::Session || right->kind == DeviceKind::Session ||
                           (with_force && force.kind == DeviceKind::Session);
  RigDevices out;
  if (any_session) {
    const std::string dir = left->kind == DeviceKind::Session ? left->path : right->kind == DeviceKind::Session ? right->path : force.path;
    auto same = [&](const DeviceName& d) {
      return d.kind == DeviceKind::Session && QDir(QString::fromStdString(d.path)) == QDir(QString::fromStdString(dir));
    };
    if (!same(*left) || !same(*right) || (with_force && !same(force)))
      return Error{"devices: a session folder replays left, right and force together; give the same folder for all of them"};
#ifdef PALPATION_HAVE_REPLAY
    auto timeline = hal::open_replay(dir, hal::ReplayOptions{}, clock);
    if (!timeline) return Error{timeline.error()};
    out.replay = *timeline;
    out.devices.left = std::make_unique<hal::ReplayCamera>(out.replay, hal::SourceId::Left);
    out.devices.right = std::make_unique<hal::ReplayCamera>(out.replay, hal::SourceId::Right);
    if (with_force) out.devices.force = std::make_unique<hal::ReplayForceSensor>(out.replay);
    out.description = "replay of " + dir;
    return out;
#else
    return Error{"session '" + left->text + "': this build has no replay devices"};
#endif
  }

  const bool sim_left = left->kind == DeviceKind::Sim, sim_right = right->kind == DeviceKind::Sim;
  const bool sim_force = with_force && force.kind == DeviceKind::Sim;
  if (sim_left || sim_right || sim_force) {
    auto rig = hal::sim::SimRig::create(sel.sim);
    if (!rig) return Error{"simulated rig: " + rig.error()};
    out.sim_rig = *rig;
  }
  out.cameras_simulated = sim_left && sim_right;
  // Emulated grabbers of one selection share one emulated kernel (and so their USB buses).
  std::shared_ptr<hal::V4l2Emulator> emulator;
  auto camera = [&](const DeviceName& n, hal::SourceId eye) -> std::unique_ptr<hal::CameraDevice> {
    switch (n.kind) {
      case DeviceKind::V4l2:
        return std::make_unique<hal::V4l2Camera>(n.v4l2, hal::linux_v4l2_syscalls(), clock);
      case DeviceKind::V4l2Emulator:
        if (!emulator) emulator = std::make_shared<hal::V4l2Emulator>();
        emulator->add(n.emulated);
        return std::make_unique<hal::V4l2Camera>(n.v4l2, emulator, clock);
      default:
        return std::make_unique<hal::sim::SimCamera>(out.sim_rig, eye, clock);
    }
  };
  out.devices.left = camera(*left, hal::SourceId::Left);
  out.devices.right = camera(*right, hal::SourceId::Right);
  if (interrogator) out.devices.force = std::move(interrogator);
  else if (with_force) out.devices.force = std::make_unique<hal::sim::SimForceSensor>(out.sim_rig, clock);
  std::ostringstream d;
  d.imbue(std::locale::classic());
  auto camera_text = [](const DeviceName& n) {
    if (n.kind == DeviceKind::Sim) return std::string("sim");
    if (n.kind == DeviceKind::V4l2Emulator)
      return "emulated grabber " + n.text.substr(std::string(hal::kV4l2EmulatorPrefix).size());
    return "V4L2 " + n.text;
  };
  if (!out.cameras_simulated) {
    d << "cameras: " << camera_text(*left) << " | " << camera_text(*right);
    if (!with_force) d << "; no force";
    if (sim_force) d << "; force: ";
  }
  if (out.sim_rig && (out.cameras_simulated || sim_force)) {
    d << (out.cameras_simulated ? "simulated rig: " : "simulated ") << hal::sim::to_string(sel.sim.scenario);
    if (sel.sim.scenario == hal::sim::Scenario::Phantom) d << ", " << hal::sim::to_string(sel.sim.tumor) << " tumour";
    d << ", seed " << sel.sim.seed << ", " << sel.sim.seconds << " s looped";
  }
  if (!interrogator_text.empty()) d << "; force: " << interrogator_text;
  out.description = d.str();
  return out;
}

}  // namespace

Result<RigDevices> make_rig_devices(const DeviceSelection& sel, std::shared_ptr<const Clock> clock) {
  const bool latency = sel.latency_left_s != 0.0 || sel.latency_right_s != 0.0 || sel.latency_force_s != 0.0;
  if (latency) {
    auto l = parse_camera_name(sel.camera_left);
    auto r = parse_camera_name(sel.camera_right);
    auto f = sel.force == "none" ? Result<DeviceName>(DeviceName{}) : parse_force_name(sel.force);
    for (const auto* n : {&l, &r, &f})
      if (*n && (*n)->kind == DeviceKind::Session)
        return Error{"device latency: a replay's times are what was recorded; give no latency with a session folder"};
  }
  auto out = make_named_devices(sel, std::move(clock));
  if (!out || !latency) return out;
  out->devices.left = with_latency(std::move(out->devices.left), sel.latency_left_s);
  out->devices.right = with_latency(std::move(out->devices.right), sel.latency_right_s);
  out->devices.force = with_latency(std::move(out->devices.force), sel.latency_force_s);
  std::ostringstream d;
  d.imbue(std::locale::classic());
  d << "; latency left " << sel.latency_left_s * 1000.0 << " ms, right " << sel.latency_right_s * 1000.0 << " ms, force "
    << sel.latency_force_s * 1000.0 << " ms";
  out->description += d.str();
  return out;
}

}  // namespace palpation::acquisition

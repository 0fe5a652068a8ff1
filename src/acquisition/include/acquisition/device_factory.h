#pragma once
// Devices from their names, the same everywhere (design.md "Interfaces"): cameras `sim`
// (default), a V4L2 path (/dev/video0, /dev/v4l/by-id/...), `v4l2:KEY=VALUE,...` (a V4L2 device
// matched by card / bus / serial, with size / fps / format), `v4l2-emulator:OPTIONS` (the real
// V4L2 backend over the emulated kernel, hal/v4l2_emulator.h); force `sim`, `sm130://HOST[:PORT]` (Micron Optics
// sm130, default port 1852), `usb:VID:PID` (hex), or a session folder (replay). It lives in
// acquisition, not in app/, because both programs (the GUI and `palpation record`/`devices`)
// need the same names and acquisition is the layer that owns devices; it uses only hal.
//
// Only what exists is built: `sim`, V4L2 cameras (hal::V4l2Camera, also over the emulator),
// `sm130://` (hal::Sm130ForceSensor), `usb:` and `imon-emulator:` (hal::ImonForceSensor) and
// session folders (replay).

#include <acquisition/capture_session.h>
#include <core/clock.h>
#include <core/result.h>
#include <hal/sim/sim_rig.h>
#include <hal/v4l2_camera.h>
#include <hal/v4l2_emulator.h>

#include <cstdint>
#include <memory>
#include <string>

namespace palpation::hal {
class ReplayTimeline;
}

namespace palpation::acquisition {

enum class DeviceKind { Sim, V4l2, V4l2Emulator, Sm130, Usb, ImonEmulator, Session };

struct DeviceName {
  DeviceKind kind = DeviceKind::Sim;
  std::string text;         // as given
  std::string path;         // V4L2 device path or session folder
  std::string host;         // sm130
  int port = 1852;          // sm130 (default port of the sm130 protocol)
  std::uint16_t vid = 0;    // usb
  std::uint16_t pid = 0;
  int usb_bus = -1;         // usb: bus=, address= (both or neither); -1 when not given
  int usb_address = -1;
  std::string usb_serial;   // usb: serial=
  std::string options;      // imon-emulator: the text after the colon
  hal::V4l2Options v4l2;               // V4l2 / V4l2Emulator: how the camera opens it
  hal::EmulatedGrabber emulated;       // V4l2Emulator: the emulated grabber
};

// Syntax only (plus "is it a folder" for session names); errors name the bad part.
// `ordinal` (0 left, 1 right) numbers an emulated grabber (its default serial and USB port).
Result<DeviceName> parse_camera_name(const std::string& name, int ordinal = 0);
Result<DeviceName> parse_force_name(const std::string& name);

struct DeviceSelection {
  std::string camera_left = "sim";
  std::string camera_right = "sim";
  std::string force = "sim";        // "none": video only
  std::string force_calib;          // FBG calibration YAML (palpation force-calibrate) for an interrogator (sm130, usb, imon-emulator);
                                    // empty: wavelengths only, no force
  hal::sim::SimRigOptions sim;      // the simulated rig behind every `sim` device
  // Fixed latency per device (acquisition/device_latency.h): its timestamps are moved back by
  // this much. Not for a session folder (a replay's times are what was recorded).
  double latency_left_s = 0.0, latency_right_s = 0.0, latency_force_s = 0.0;
};

// The devices plus what they share: the simulated rig (ground truth, calibration) or the
// replay timeline (pause/step/seek), whichever was used.
struct RigDevices {
  CaptureDevices devices;
  std::shared_ptr<const hal::sim::SimRig> sim_rig;
  std::shared_ptr<hal::ReplayTimeline> replay;
  bool cameras_simulated = false;  // both cameras are the simulated rig's (its calibration describes them)
  std::string description;  // one line, e.g. "simulated rig: phantom, oval tumour, seed 1"
};

// Builds left, right and force devices. Every `sim` device shares one SimRig; every device
// naming the same session folder shares one replay timeline. Mixing a session folder with
// live or simulated devices is refused (their clocks would disagree).
Result<RigDevices> make_rig_devices(const DeviceSelection& selection, std::shared_ptr<const Clock> clock);

}  // namespace palpation::acquisition

// palpation devices [--json]: the video capture devices (V4L2) this machine has, with their
// links, card, bus, driver and formats (sizes, rates); says so when there are none. Force sensors
// are not discovered: an sm130 interrogator is named by its address.
#include "cli/commands.h"

#include <hal/v4l2_camera.h>
#include <hal/v4l2_emulator.h>
#include <pipeline/device_options.h>

#include <ostream>

namespace palpation::cli {

namespace {

const std::vector<OptionSpec> kSpecs = {
    {"json", "", "print one JSON object: video_capture_devices (path, by_id, by_path, serial, card, bus, driver, "
                 "name, formats with sizes and fps) and skipped (path, reason)", false},
    {"emulate", "NAME[;NAME...]", "list emulated grabbers (v4l2-emulator:OPTIONS, ';' between them) instead of this "
                                  "machine's devices (to try the command without hardware)", false},
};

}  // namespace

int run_devices(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto args = Args::parse(argv, kSpecs);
  if (!args) {
    err << "palpation devices: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("devices", "[--json] [--emulate NAME[;NAME...]]",
                 "Lists the video capture devices (V4L2: /dev/video*, their /dev/v4l/by-id and by-path links, card,\n"
                 "bus, driver, formats with sizes and rates) and the camera name to give for each (--left/--camera-left).\n"
                 "Says \"no video capture devices found\" when there are none. Force sensors are not discovered: name\n"
                 "an sm130 interrogator by its address (--force sm130://HOST[:PORT]).",
                 kSpecs);
    return 0;
  }
  if (!args->positional().empty()) {
    err << "palpation devices: unexpected argument '" << args->positional().front() << "'\n";
    return 2;
  }
  hal::V4l2Listing listing;
  if (auto e = args->get("emulate")) {
    auto emulator = std::make_shared<hal::V4l2Emulator>();
    std::string rest = *e;
    int ordinal = 0;
    while (!rest.empty()) {
      const auto semi = rest.find(';');
      const std::string name = rest.substr(0, semi);
      rest = semi == std::string::npos ? std::string() : rest.substr(semi + 1);
      auto parsed = hal::parse_v4l2_emulator_name(name, ordinal++);
      if (!parsed) {
        err << "palpation devices: --emulate: " << parsed.error() << "\n";
        return 2;
      }
      emulator->add(parsed->grabber);
    }
    listing = hal::list_v4l2_devices(*emulator);
  } else {
    listing = hal::list_v4l2_devices(*hal::linux_v4l2_syscalls());
  }
  if (args->flag("json")) {
    out << pipeline::v4l2_listing_json(listing);
  } else {
    out << pipeline::v4l2_listing_text(listing);
    out << "force sensors are not discovered: name an sm130 interrogator by its address (--force sm130://HOST[:PORT])\n";
  }
  return 0;
}

}  // namespace palpation::cli

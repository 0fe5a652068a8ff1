// palpation-sm130-sim: the simulated sm130 interrogator as a program (docs/force.md), for trying
// `palpation record --force sm130://127.0.0.1:PORT` without the instrument. It serves the
// simulated rig's FBG samples (or a recorded force.csv, looped) at --rate Hz and prints
// "port=N" once listening. Misbehaviour on command, one per line on stdin:
//   stall S | drop | truncate N | garbage N | channels N | badwl N | quit
#include <hal/force_calibration.h>
#include <hal/sim/sim_rig.h>
#include <hal/sm130_sim_server.h>

#include <core/numbers.h>

#include <csignal>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

using namespace palpation;

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int usage(const char* why) {
  if (why) std::cerr << "palpation-sm130-sim: " << why << "\n";
  std::cerr << "usage: palpation-sm130-sim [--port N (0: any free)] [--rate HZ (default 1000)] [--force-csv FILE]\n"
               "                           [--seed N] [--write-calib FILE.yaml] [--seconds S (0: until quit)]\n"
               "stdin: stall S | drop | truncate N | garbage N | channels N | badwl N | quit\n";
  return why ? 2 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  hal::Sm130SimServerOptions so;
  so.port = hal::sm130::kDefaultPort;
  std::string force_csv, write_calib;
  std::uint64_t seed = 1;
  double seconds = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](double& out) {
      if (i + 1 >= argc || !numbers::parse_double(argv[i + 1], out)) return false;
      ++i;
      return true;
    };
    double v = 0;
    if (a == "--help" || a == "-h") return usage(nullptr);
    if (a == "--port" && value(v) && v >= 0 && v <= 65535) so.port = static_cast<int>(v);
    else if (a == "--rate" && value(v) && v > 0 && v <= 100000) so.rate_hz = v;
    else if (a == "--seed" && value(v) && v >= 0) seed = static_cast<std::uint64_t>(v);
    else if (a == "--seconds" && value(v) && v >= 0) seconds = v;
    else if (a == "--force-csv" && i + 1 < argc) force_csv = argv[++i];
    else if (a == "--write-calib" && i + 1 < argc) write_calib = argv[++i];
    else return usage(("bad or incomplete option '" + a + "'").c_str());
  }
  hal::FbgSampleSource source;
  std::shared_ptr<const hal::sim::SimRig> rig;
  if (!force_csv.empty()) {
    auto s = hal::fbg_source_from_force_csv(force_csv);
    if (!s) return usage(s.error().c_str());
    source = *s;
  } else {
    hal::sim::SimRigOptions ro;
    ro.seed = seed;
    ro.force_rate_hz = so.rate_hz;
    auto r = hal::sim::SimRig::create(ro);
    if (!r) return usage(r.error().c_str());
    rig = *r;
    source = hal::fbg_source_from_rig(rig);
  }
  if (!write_calib.empty()) {
    if (!rig) return usage("--write-calib needs the simulated rig (not --force-csv)");
    if (Status s = hal::save_fbg_calibration(write_calib, rig->fbg_calibration()); !s) return usage(s.error().c_str());
  }
  auto server = hal::Sm130SimServer::start(so, source);
  if (!server) {
    std::cerr << "palpation-sm130-sim: " << server.error() << "\n";
    return 1;
  }
  std::cout << "port=" << (*server)->port() << std::endl;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // Commands on a reader thread; the main thread watches for the end.
  std::thread commands([&] {
    std::string line;
    while (!g_stop && std::getline(std::cin, line)) {
      std::istringstream in(line);
      std::string cmd;
      double n = 0;
      in >> cmd;
      in >> n;
      auto& s = **server;
      if (cmd == "stall") s.stall(n);
      else if (cmd == "drop") s.drop_connection();
      else if (cmd == "truncate") s.send_truncated(static_cast<int>(n));
      else if (cmd == "garbage") s.send_garbage(static_cast<int>(n));
      else if (cmd == "channels") s.send_wrong_channels(static_cast<int>(n));
      else if (cmd == "badwl") s.send_bad_wavelength(static_cast<int>(n));
      else if (cmd == "quit") { g_stop = 1; break; }
      else if (!cmd.empty()) { std::cerr << "unknown command '" << cmd << "'\n"; continue; }
      std::cout << "ok " << cmd << std::endl;
    }
  });
  commands.detach();  // (blocked in getline when stdin stays open; the process ends anyway)
  const auto t0 = std::chrono::steady_clock::now();
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (seconds > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= seconds) break;
  }
  const auto& s = **server;
  std::cout << "samples=" << s.samples_acquired() << " replies=" << s.replies_sent() << " connections=" << s.connections()
            << " overwritten=" << s.samples_overwritten() << std::endl;
  (*server)->stop();
  std::_Exit(0);  // the detached reader may still sit in getline
}

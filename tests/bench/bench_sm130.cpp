// sm130 interrogator figures (docs/force.md "Benchmarks"):
//  1. decode throughput: the reply framing + #GET_DATA decoder over an in-memory stream of
//     replies (one core), samples per second;
//  2. latency: the simulated sm130 server on 127.0.0.1 acquiring at 1 kHz, Sm130ForceSensor
//     reading it; for every sample, the time from its acquisition in the server (the moment
//     #GET_DATA could first return it) to read() handing it to the application, p50/p99/max,
//     with the application blocking in read() (as fast as it can) and, second, reading once per
//     30 ms capture round (the workstation); lost = serials never delivered.
// Run: bench_sm130 [seconds per latency run]   (default 10)
#include <hal/sm130_protocol.h>
#include <hal/sm130_sensor.h>
#include <hal/sm130_sim_server.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <vector>

using namespace palpation;
using namespace palpation::hal;
using Steady = std::chrono::steady_clock;

namespace {

void bench_decode() {
  const int n = 200'000;
  std::vector<std::uint8_t> stream;
  sm130::Header h;
  h.peaks_per_channel = {1, 1, 1, 1};
  h.granularity = 1'000'000;
  h.start_wavelength_raw = 1510u * 1'000'000u;
  h.end_wavelength_raw = 1590u * 1'000'000u;
  for (int i = 0; i < n; ++i) {
    h.serial = static_cast<std::uint32_t>(i);
    const auto f = sm130::frame(sm130::encode_data(h, {1535'000'000u + static_cast<std::uint32_t>(i % 1000), 1540'000'000u,
                                                       1545'000'000u, 1550'000'000u}));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  double best = 1e9;
  std::uint64_t checksum = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = Steady::now();
    sm130::FrameReader reader(1024);
    std::vector<std::uint8_t> payload;
    int ok = 0;
    for (std::size_t pos = 0; pos < stream.size(); pos += 16384) {  // socket-sized reads
      reader.append(stream.data() + pos, std::min<std::size_t>(16384, stream.size() - pos));
      while (reader.next(payload)) {
        const auto d = sm130::decode_data(payload.data(), payload.size(), sm130::DecodeOptions{});
        if (d.ok()) {
          ++ok;
          checksum += d.reply.header.serial;
        }
      }
    }
    const double s = std::chrono::duration<double>(Steady::now() - t0).count();
    if (ok != n) {
      std::printf("decode: FAILED, %d of %d decoded\n", ok, n);
      std::exit(1);
    }
    best = std::min(best, s);
  }
  std::printf("decode: %d replies (%zu bytes) in %.2f ms (best of 5): %.2f M samples/s on one core (checksum %llu)\n", n,
              stream.size(), best * 1e3, n / best / 1e6, static_cast<unsigned long long>(checksum % 1000));
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * static_cast<double>(v.size() - 1) + 0.5)))];
}

int bench_latency(double seconds, double round_s) {
  auto server = Sm130SimServer::start({}, [](std::uint64_t s) {
    return std::array<double, 4>{1535.0 + 1e-4 * static_cast<double>(s % 100), 1540.0, 1545.0, 1550.0};
  });
  if (!server) {
    std::printf("latency: %s\n", server.error().c_str());
    return 1;
  }
  Sm130Options o;
  o.port = (*server)->port();
  Sm130ForceSensor sensor(o, std::make_shared<MonotonicClock>());
  if (Status st = sensor.open(); !st) {
    std::printf("latency: %s\n", st.error().c_str());
    return 1;
  }
  std::vector<double> latency_ms;
  latency_ms.reserve(static_cast<std::size_t>(seconds * 1100));
  std::uint64_t first = ~0ull, last = 0, received = 0, order_errors = 0;
  const auto t0 = Steady::now();
  while (std::chrono::duration<double>(Steady::now() - t0).count() < seconds) {
    if (round_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(round_s));
    auto r = sensor.read(0.1);
    const auto now = Steady::now();
    if (!r) continue;
    for (const auto& s : *r) {
      if (received > 0 && s.serial <= last) ++order_errors;
      first = std::min(first, s.serial);
      last = std::max(last, s.serial);
      ++received;
      latency_ms.push_back(std::chrono::duration<double, std::milli>(now - (*server)->acquisition_time(s.serial)).count());
    }
  }
  const auto st = sensor.stats();
  sensor.close();
  const std::uint64_t expected = received ? last - first + 1 : 0;
  std::printf("latency (%s): %.0f s at 1 kHz, %llu samples, lost %llu, repeats delivered %llu, gaps %llu, refused %llu, "
              "link losses %llu; acquisition -> application p50 %.3f ms, p99 %.3f ms, max %.3f ms\n",
              round_s > 0 ? "reading every 30 ms" : "blocking read", seconds, static_cast<unsigned long long>(received),
              static_cast<unsigned long long>(expected - std::min(expected, received)),
              static_cast<unsigned long long>(order_errors), static_cast<unsigned long long>(st.gaps),
              static_cast<unsigned long long>(st.truncated + st.garbage + st.wrong_channel_count + st.bad_wavelength),
              static_cast<unsigned long long>(st.link_losses), pct(latency_ms, 0.5), pct(latency_ms, 0.99),
              pct(latency_ms, 1.0));
  (*server)->stop();
  return expected == received && order_errors == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 10.0;
  if (!(seconds > 0 && seconds <= 3600)) {
    std::fprintf(stderr, "usage: bench_sm130 [seconds per latency run, default 10]\n");
    return 2;
  }
  bench_decode();
  int rc = bench_latency(seconds, 0.0);
  rc |= bench_latency(seconds, 0.030);
  return rc;
}

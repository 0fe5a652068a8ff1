// I-MON USB spectrometer figures (docs/force.md "Benchmarks"), on one core:
//  1. decode throughput: FTDI status stripping (64-byte packets) + the reply decoder over an
//     in-memory stream of 512- and 256-pixel spectrum replies, spectra per second; then with the
//     four-peak fit as well (= samples per second); the sm130 decode figure beside them;
//  2. peak-fit accuracy in pm on synthetic spectra with known peaks (random subpixel positions),
//     both methods, at several noise levels (counts, on 30,000-count peaks);
//  3. end to end: ImonForceSensor reading the byte-level emulator at its default 1 kHz for a few
//     seconds: samples per second, lost = spectra the emulator delivered that never became samples.
// Run: bench_imon [seconds for the end-to-end run]   (default 5)
#include <hal/imon_emulator.h>
#include <hal/imon_peaks.h>
#include <hal/imon_protocol.h>
#include <hal/imon_sensor.h>
#include <hal/sm130_protocol.h>
#include <hal/usb_serial_transport.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <thread>
#include <vector>

using namespace palpation;
using namespace palpation::hal;
using Steady = std::chrono::steady_clock;

namespace {

double since(Steady::time_point t0) { return std::chrono::duration<double>(Steady::now() - t0).count(); }

// n spectrum replies as the FTDI bridge delivers them: 64-byte packets, each led by two status bytes.
std::vector<std::uint8_t> ftdi_stream(int pixels, int n) {
  const auto poly = imon::example_polynomial(pixels);
  std::mt19937_64 rng(1);
  imon::SyntheticSpectrumOptions so;
  so.noise_counts = 40.0;
  std::vector<std::uint8_t> replies;
  for (int i = 0; i < 64; ++i) {  // 64 distinct spectra, repeated
    const double d = 0.1 * std::sin(0.1 * i);
    const auto r = imon::encode_spectrum_reply(imon::synthetic_spectrum(pixels, poly, {1530 + d, 1540 - d, 1550 + d, 1560 - d}, so, &rng));
    replies.insert(replies.end(), r.begin(), r.end());
  }
  std::vector<std::uint8_t> payload;
  for (int i = 0; i < n / 64; ++i) payload.insert(payload.end(), replies.begin(), replies.end());
  std::vector<std::uint8_t> out;
  for (std::size_t pos = 0; pos < payload.size(); pos += 62) {
    out.push_back(0x01);
    out.push_back(0x60);
    out.insert(out.end(), payload.begin() + static_cast<std::ptrdiff_t>(pos),
               payload.begin() + static_cast<std::ptrdiff_t>(std::min(payload.size(), pos + 62)));
  }
  return out;
}

void bench_imon_decode(int pixels, bool fit) {
  const int n = fit ? 20'000 : 100'000;
  const auto stream = ftdi_stream(pixels, n);
  const auto poly = imon::example_polynomial(pixels);
  double best = 1e9;
  int spectra = 0, samples = 0;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = Steady::now();
    imon::ReplyReader reader(imon::ReaderOptions{pixels, 256});
    reader.expect(imon::Expect::Spectrum);
    std::vector<std::uint8_t> bytes;
    imon::Reply r;
    spectra = samples = 0;
    for (std::size_t pos = 0; pos < stream.size(); pos += 4096) {  // bulk-in transfers of 64 packets
      bytes.clear();
      strip_ftdi_status(stream.data() + pos, std::min<std::size_t>(4096, stream.size() - pos), 64, bytes);
      reader.append(bytes.data(), bytes.size());
      while (reader.next(r)) {
        ++spectra;
        if (fit && imon::find_fbg_peaks(r.counts, poly, imon::PeakFitOptions{}).ok) ++samples;
      }
    }
    best = std::min(best, since(t0));
  }
  const int expected = n / 64 * 64;
  if (spectra != expected || (fit && samples != expected)) {
    std::printf("imon decode: FAILED, %d spectra / %d samples of %d\n", spectra, samples, expected);
    std::exit(1);
  }
  if (fit)
    std::printf("imon %d px: strip + decode + 4-peak Gaussian fit: %d spectra in %.1f ms: %.0f k samples/s on one core\n", pixels,
                spectra, best * 1e3, spectra / best / 1e3);
  else
    std::printf("imon %d px: strip + decode: %d spectra (%.1f MB) in %.1f ms: %.0f k spectra/s on one core (%.0f MB/s)\n", pixels,
                spectra, stream.size() / 1e6, best * 1e3, spectra / best / 1e3, stream.size() / best / 1e6);
}

void bench_sm130_decode() {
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
  int ok = 0;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = Steady::now();
    sm130::FrameReader reader(1024);
    std::vector<std::uint8_t> payload;
    ok = 0;
    for (std::size_t pos = 0; pos < stream.size(); pos += 16384) {
      reader.append(stream.data() + pos, std::min<std::size_t>(16384, stream.size() - pos));
      while (reader.next(payload)) ok += sm130::decode_data(payload.data(), payload.size(), sm130::DecodeOptions{}).ok();
    }
    best = std::min(best, since(t0));
  }
  std::printf("sm130 (for comparison): framing + #GET_DATA decode: %d replies in %.1f ms: %.2f M samples/s on one core\n", ok,
              best * 1e3, ok / best / 1e6);
}

void bench_accuracy() {
  std::printf("peak fit accuracy, 2000 spectra x 4 peaks each, random subpixel positions, 0.5 nm FWHM, 30000-count peaks:\n");
  std::printf("  pixels method    noise(counts)  rms(pm)  max(pm)  fit time(us/spectrum)\n");
  for (int pixels : {512, 256})
    for (imon::PeakMethod m : {imon::PeakMethod::Gaussian, imon::PeakMethod::Centroid})
      for (double noise : {0.0, 10.0, 40.0, 150.0, 500.0}) {
        const auto poly = imon::example_polynomial(pixels);
        imon::PeakFitOptions o;
        o.method = m;
        imon::SyntheticSpectrumOptions s;
        s.noise_counts = noise;
        std::mt19937_64 rng(11);
        std::uniform_real_distribution<double> off(-2.5, 2.5);
        double worst = 0.0, sum2 = 0.0, fit_s = 0.0;
        int n = 0, failed = 0;
        for (int k = 0; k < 2000; ++k) {
          const std::array<double, 4> t{1530 + off(rng), 1540 + off(rng), 1550 + off(rng), 1560 + off(rng)};
          const auto c = imon::synthetic_spectrum(pixels, poly, t, s, &rng);
          const auto t0 = Steady::now();
          const auto f = imon::find_fbg_peaks(c, poly, o);
          fit_s += since(t0);
          if (!f.ok) {
            ++failed;
            continue;
          }
          for (int i = 0; i < 4; ++i) {
            const double e = (f.wavelength_nm[static_cast<std::size_t>(i)] - t[static_cast<std::size_t>(i)]) * 1e3;
            worst = std::max(worst, std::abs(e));
            sum2 += e * e;
            ++n;
          }
        }
        std::printf("  %6d %-9s %13.0f %8.3f %8.3f %10.2f%s\n", pixels, imon::to_string(m), noise, std::sqrt(sum2 / std::max(1, n)),
                    worst, fit_s / 2000 * 1e6, failed ? "  (some refused)" : "");
        if (failed) std::printf("         %d spectra refused\n", failed);
      }
}

void bench_end_to_end(double seconds) {
  auto emu = ImonEmulator::create({});
  FtdiPortOptions p;
  p.selector.vid = 0x0403;
  p.selector.pid = 0x6001;
  ImonOptions so;
  so.name = "imon-emulator:";
  ImonForceSensor sensor(so, std::make_shared<MonotonicClock>(), std::make_unique<FtdiSerialPort>(emu, p));
  if (Status s = sensor.open(); !s) {
    std::printf("end to end: FAILED to open: %s\n", s.error().c_str());
    std::exit(1);
  }
  std::size_t got = 0;
  std::uint64_t expect_serial = 0;
  bool in_order = true;
  const auto t0 = Steady::now();
  while (since(t0) < seconds) {
    auto r = sensor.read(0.03);
    if (!r) continue;
    for (const auto& s : *r) in_order = in_order && s.serial == expect_serial++;
    got += r->size();
    std::this_thread::sleep_for(std::chrono::milliseconds(30));  // the capture round
  }
  const double el = since(t0);
  emu->hold(true);  // no new measurements: drain what is on its way, then compare counts
  for (int quiet = 0; quiet < 3;) {
    auto r = sensor.read(0.05);
    if (r) {
      for (const auto& s : *r) in_order = in_order && s.serial == expect_serial++;
      got += r->size();
      quiet = 0;
    } else {
      ++quiet;
    }
  }
  sensor.close();
  const auto st = sensor.stats();
  std::printf("end to end (emulator at 1 kHz, read every 30 ms, %.1f s): %zu samples, %.0f samples/s, delivered by the emulator "
              "%llu, lost %lld, in order %s, naks %llu\n",
              el, got, got / el, static_cast<unsigned long long>(emu->spectra_delivered()),
              static_cast<long long>(emu->spectra_delivered()) - static_cast<long long>(got), in_order ? "yes" : "NO",
              static_cast<unsigned long long>(st.naks));
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 5.0;
  for (int pixels : {512, 256}) bench_imon_decode(pixels, false);
  for (int pixels : {512, 256}) bench_imon_decode(pixels, true);
  bench_sm130_decode();
  bench_accuracy();
  bench_end_to_end(seconds > 0 ? seconds : 5.0);
  return 0;
}

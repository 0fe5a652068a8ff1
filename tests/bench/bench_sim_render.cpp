// Simulated rig render cost (issue 2 item 4). Prints its figures; not run by ctest.
//   bench_sim_render [frames=60] [runs=3]
// For each scenario: rig creation, first render (builds the textures), then the median time of
// one stereo pair (render()) over `frames` spread-out frames, and of 1 s of force samples.
// Wall time with OpenCV's default threads and CPU time of the calling thread with one
// OpenCV thread (robust on a shared machine). Medians over `runs` runs.
#include <hal/sim/sim_rig.h>

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <vector>

namespace sim = palpation::hal::sim;

namespace {

double wall_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Figures {
  double create_ms, first_ms, pair_wall_ms, pair_cpu_ms, force_1s_ms;
};

Figures run_once(sim::Scenario scenario, int frames, int threads) {
  cv::setNumThreads(threads);
  sim::SimRigOptions o;
  o.scenario = scenario;
  const double t0 = wall_ms();
  auto rig = sim::SimRig::create(o);
  if (!rig) {
    std::fprintf(stderr, "%s\n", rig.error().c_str());
    std::exit(1);
  }
  Figures f{};
  f.create_ms = wall_ms() - t0;
  cv::Mat l, r;
  const double t1 = wall_ms();
  (*rig)->render(0, l, r);
  f.first_ms = wall_ms() - t1;
  std::vector<double> wall, cpu;
  const std::int64_t n = (*rig)->frame_count();
  for (int i = 1; i <= frames; ++i) {
    const std::int64_t k = (i * 37) % n;  // out of order on purpose
    const double w = wall_ms(), c = cpu_ms();
    (*rig)->render(k, l, r);
    cpu.push_back(cpu_ms() - c);
    wall.push_back(wall_ms() - w);
  }
  f.pair_wall_ms = median(wall);
  f.pair_cpu_ms = median(cpu);
  const double t2 = wall_ms();
  const auto s = (*rig)->force_samples(5.0, 6.0);
  f.force_1s_ms = wall_ms() - t2;
  if (s.size() != 1000) std::exit(1);
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 60;
  const int runs = argc > 2 ? std::atoi(argv[2]) : 3;
  const int default_threads = cv::getNumThreads();
  std::printf("simulated rig, 640x480 BGR stereo pairs, medians of %d runs x %d frames\n", runs, frames);
  std::printf("%-8s %10s %12s %16s %18s %14s\n", "scenario", "create_ms", "first_pair", "pair_wall_ms", "pair_cpu_1thr_ms",
              "force_1s_ms");
  for (sim::Scenario sc : {sim::Scenario::Phantom, sim::Scenario::Stage, sim::Scenario::Lung}) {
    std::vector<double> c, fi, pw, pc, fo;
    for (int r = 0; r < runs; ++r) {
      const Figures a = run_once(sc, frames, default_threads);
      const Figures b = run_once(sc, frames, 1);
      c.push_back(a.create_ms);
      fi.push_back(a.first_ms);
      pw.push_back(a.pair_wall_ms);
      pc.push_back(b.pair_cpu_ms);
      fo.push_back(a.force_1s_ms);
    }
    std::printf("%-8s %10.1f %12.1f %16.2f %18.2f %14.2f\n", sim::to_string(sc), median(c), median(fi), median(pw),
                median(pc), median(fo));
  }
  return 0;
}

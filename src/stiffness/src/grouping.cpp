#include "stiffness/grouping.h"

#include <locale>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <tuple>

namespace palpation::stiffness {

const char* to_string(Feature f) {
  switch (f) {
    case Feature::DepthAtTarget: return "depth";
    case Feature::DMax: return "dmax";
    case Feature::HcK: return "hc_k";
    case Feature::ElasticDepth: return "elastic_depth";
    case Feature::HcDepth: return "hc_depth";
  }
  return "?";
}

bool parse_feature(const std::string& name, Feature& out) {
  if (name == "depth") out = Feature::DepthAtTarget;
  else if (name == "dmax") out = Feature::DMax;
  else if (name == "hc_k") out = Feature::HcK;
  else if (name == "elastic_depth") out = Feature::ElasticDepth;
  else if (name == "hc_depth") out = Feature::HcDepth;
  else return false;
  return true;
}

const char* to_string(GroupingStatus s) {
  switch (s) {
    case GroupingStatus::Contrast: return "contrast";
    case GroupingStatus::NoContrast: return "no_contrast";
    case GroupingStatus::TooFewPoints: return "too_few_points";
    case GroupingStatus::AllIdentical: return "all_identical";
  }
  return "?";
}

const char* to_string(StiffnessClass c) {
  switch (c) {
    case StiffnessClass::None: return "none";
    case StiffnessClass::Stiff: return "stiff";
    case StiffnessClass::Soft: return "soft";
  }
  return "?";
}

namespace {

struct Run {
  std::vector<int> labels;
  std::vector<double> centers;
  double within = std::numeric_limits<double>::infinity();
};

Run lloyd(const std::vector<double>& x, std::vector<double> c, int max_it) {
  const std::size_t n = x.size();
  const std::size_t k = c.size();
  Run r;
  r.labels.assign(n, 0);
  for (int it = 0; it < max_it; ++it) {
    bool changed = it == 0;
    for (std::size_t i = 0; i < n; ++i) {  // assign to the nearest centre
      int best = 0;
      for (std::size_t j = 1; j < k; ++j)
        if (std::abs(x[i] - c[j]) < std::abs(x[i] - c[static_cast<std::size_t>(best)])) best = static_cast<int>(j);
      if (best != r.labels[i]) { r.labels[i] = best; changed = true; }
    }
    std::vector<double> sum(k, 0.0);
    std::vector<int> cnt(k, 0);
    for (std::size_t i = 0; i < n; ++i) { sum[static_cast<std::size_t>(r.labels[i])] += x[i]; ++cnt[static_cast<std::size_t>(r.labels[i])]; }
    for (std::size_t j = 0; j < k; ++j)
      if (cnt[j]) c[j] = sum[j] / cnt[j];  // an emptied cluster keeps its centre
    if (!changed) break;
  }
  r.within = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = x[i] - c[static_cast<std::size_t>(r.labels[i])];
    r.within += d * d;
  }
  r.centers = std::move(c);
  return r;
}

// k-means++: the first centre uniformly, each next one with probability proportional to D^2.
std::vector<double> plus_plus(const std::vector<double>& x, std::size_t k, std::mt19937_64& rng) {
  std::vector<double> c;
  std::uniform_int_distribution<std::size_t> pick(0, x.size() - 1);
  c.push_back(x[pick(rng)]);
  std::vector<double> d2(x.size());
  while (c.size() < k) {
    double total = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      double m = std::numeric_limits<double>::infinity();
      for (double cj : c) m = std::min(m, (x[i] - cj) * (x[i] - cj));
      d2[i] = m;
      total += m;
    }
    if (!(total > 0)) break;
    std::uniform_real_distribution<double> u(0.0, total);
    double r = u(rng), acc = 0;
    std::size_t chosen = x.size() - 1;
    for (std::size_t i = 0; i < x.size(); ++i) {
      acc += d2[i];
      if (acc >= r) { chosen = i; break; }
    }
    c.push_back(x[chosen]);
  }
  return c;
}

}  // namespace

KMeansResult kmeans_1d(const std::vector<double>& values, const KMeansOptions& o) {
  KMeansResult out;
  const std::size_t n = values.size();
  if (n == 0) return out;
  std::vector<double> distinct = values;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::max(o.k, 1)), distinct.size());
  std::mt19937_64 rng(o.seed);
  Run best;
  for (int r = 0; r < std::max(o.restarts, 1); ++r) {
    Run run = lloyd(values, plus_plus(values, k, rng), o.max_iterations);
    if (run.within < best.within) best = std::move(run);
  }
  // Number clusters by ascending centre.
  std::vector<std::size_t> order(best.centers.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return best.centers[a] < best.centers[b]; });
  std::vector<int> rank(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) rank[order[i]] = static_cast<int>(i);
  out.centers.resize(order.size());
  out.sizes.assign(order.size(), 0);
  for (std::size_t i = 0; i < order.size(); ++i) out.centers[i] = best.centers[order[i]];
  out.labels.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    out.labels[i] = rank[static_cast<std::size_t>(best.labels[i])];
    ++out.sizes[static_cast<std::size_t>(out.labels[i])];
  }
  out.within_ss = best.within;
  const double mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(n);
  for (double v : values) out.total_ss += (v - mean) * (v - mean);
  return out;
}

namespace {

// The optimal 1-D split in two (what k-means with k = 2 converges to at best) of ascending
// values: prefix sums, every cut. The null distributions use it: exact, and much cheaper than k-means.
struct TwoSplit {
  double gap = 0.0;    // group_gap of the split
  double ratio = 1.0;  // larger / smaller group mean (values > 0)
  double explained = 0.0;  // R^2 of the split
};
TwoSplit best_two_split_sorted(const std::vector<double>& x) {
  const std::size_t n = x.size();
  double total = 0, total_sq = 0;
  for (double v : x) { total += v; total_sq += v * v; }
  double best_within = std::numeric_limits<double>::infinity(), best_gap = 0.0, best_ratio = 1.0;
  double left = 0, left_sq = 0;
  for (std::size_t i = 1; i < n; ++i) {
    left += x[i - 1];
    left_sq += x[i - 1] * x[i - 1];
    const double nl = static_cast<double>(i), nr = static_cast<double>(n - i);
    const double within = (left_sq - left * left / nl) + ((total_sq - left_sq) - (total - left) * (total - left) / nr);
    if (within < best_within) {
      best_within = within;
      const double a = left / nl, b = (total - left) / nr;
      best_gap = std::abs(b - a);
      best_ratio = std::max(a, b) / std::min(a, b);
    }
  }
  TwoSplit out;
  out.ratio = best_ratio;
  const double total_ss = total_sq - total * total / static_cast<double>(n);
  out.explained = total_ss > 0 && std::isfinite(best_within) ? 1.0 - best_within / total_ss : 0.0;
  if (n >= 3) out.gap = best_within > 0 ? best_gap / std::sqrt(best_within / static_cast<double>(n - 2)) : HUGE_VAL;
  return out;
}

// Softest vs stiffest cluster mean, >= 1 (the same whichever way the feature runs).
double group_ratio(const std::vector<double>& centers, bool) {
  if (centers.size() < 2) return 1.0;
  const double a = centers.front(), b = centers.back();
  return std::max(a, b) / std::min(a, b);
}

}  // namespace

double group_gap(const KMeansResult& c) {
  const std::size_t k = c.centers.size();
  int n = 0;
  for (int size : c.sizes) n += size;
  if (k < 2 || n <= static_cast<int>(k)) return 0.0;
  if (!(c.within_ss > 0)) return c.centers.back() > c.centers.front() ? HUGE_VAL : 0.0;
  const double pooled_sd = std::sqrt(c.within_ss / (n - static_cast<int>(k)));
  return std::abs(c.centers.back() - c.centers.front()) / pooled_sd;
}

namespace {

// The null distributions are deterministic given what they are drawn from (statistic, n, k,
// cv, seed, draws): each is drawn once, kept sorted, and a p-value is a binary search. The
// cache is bounded (cleared past kMaxNulls entries) and shared by threads under one mutex.
enum class NullStat { Explained, Gap, Ratio };

struct NullKey {
  NullStat stat;
  int n, k, samples, restarts;
  double cv;
  std::uint64_t seed;
  bool operator<(const NullKey& o) const {
    return std::tie(stat, n, k, samples, restarts, cv, seed) < std::tie(o.stat, o.n, o.k, o.samples, o.restarts, o.cv, o.seed);
  }
};

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Draw `index` of Monte-Carlo sample `sample`: a standard normal value that is a function of
// (seed, sample, index) alone (a hashed counter, Box-Muller). So the sample of n + 1 values is
// the sample of n plus one draw, and a null is the same, value for value, whether it was drawn
// from scratch or grown from a smaller n.
double null_draw(std::uint64_t seed, std::uint64_t sample, std::uint64_t index) {
  const std::uint64_t h = splitmix64(splitmix64(seed) ^ (sample << 32) ^ index);
  const double u1 = static_cast<double>((h >> 11) + 1) * 0x1.0p-53;               // (0, 1]
  const double u2 = static_cast<double>(splitmix64(h) >> 11) * 0x1.0p-53;         // [0, 1)
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// The k = 2 nulls' Monte-Carlo samples of one seed, each kept sorted (ascending) at the size
// last asked for. The live analysis regroups after every press with one point more: growing
// the samples by one insertion each costs ~1000 draws, where drawing and sorting them again
// cost ~1000 n (about 10 ms a press at 80 points before; docs/stiffness.md).
struct NullSamples {
  int n = 0;
  std::vector<std::vector<double>> sorted;
};

void draw_sorted_sample(std::uint64_t seed, std::size_t s, int n, std::vector<double>& out) {
  out.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(i)] = null_draw(seed, s, static_cast<std::uint64_t>(i));
  std::sort(out.begin(), out.end());
}

// `samples` sorted samples of n draws: the bank grown to n when n is not smaller than its size,
// a temporary drawn from scratch otherwise (same values either way).
const std::vector<std::vector<double>>& null_samples(NullSamples& bank, std::uint64_t seed, int n, int samples,
                                                     std::vector<std::vector<double>>& scratch) {
  constexpr int kMaxBankN = 1000;  // 1000 samples x 1000 values: 8 MB at most
  if (n < bank.n || n > kMaxBankN) {
    scratch.resize(static_cast<std::size_t>(samples));
    for (std::size_t s = 0; s < scratch.size(); ++s) draw_sorted_sample(seed, s, n, scratch[s]);
    return scratch;
  }
  for (std::size_t s = 0; s < bank.sorted.size(); ++s) {
    auto& x = bank.sorted[s];
    for (int i = bank.n; i < n; ++i) {
      const double z = null_draw(seed, s, static_cast<std::uint64_t>(i));
      x.insert(std::upper_bound(x.begin(), x.end(), z), z);
    }
  }
  bank.n = n;
  while (bank.sorted.size() < static_cast<std::size_t>(samples)) {
    bank.sorted.emplace_back();
    draw_sorted_sample(seed, bank.sorted.size() - 1, n, bank.sorted.back());
  }
  return bank.sorted;
}

std::shared_ptr<const std::vector<double>> null_distribution(NullStat stat, int n, const KMeansOptions& km,
                                                             const ContrastOptions& o) {
  constexpr std::size_t kMaxNulls = 512;
  static std::mutex nulls_mutex;  // guards nulls and banks
  static std::map<NullKey, std::shared_ptr<const std::vector<double>>> nulls;
  static std::map<std::uint64_t, NullSamples> banks;
  const int restarts = std::min(km.restarts, 3);  // 1-D: few restarts already find the optimum
  const NullKey key{stat, n, km.k, o.null_samples, restarts, stat == NullStat::Ratio ? o.homogeneous_cv : 0.0, o.seed};
  std::lock_guard<std::mutex> lock(nulls_mutex);
  if (auto it = nulls.find(key); it != nulls.end()) return it->second;
  auto out = std::make_shared<std::vector<double>>();
  out->reserve(static_cast<std::size_t>(o.null_samples));
  if (km.k == 2) {
    // One Gaussian sample of n: the ratio null on values 1 + cv z (kept > 0), the scale-free
    // gap and R^2 on z itself; the optimal split in two is exact (best_two_split_sorted).
    std::vector<std::vector<double>> scratch;
    const auto& samples = null_samples(banks[o.seed], o.seed, n, o.null_samples, scratch);
    std::vector<double> x(static_cast<std::size_t>(n));
    for (int s = 0; s < o.null_samples; ++s) {
      const auto& z = samples[static_cast<std::size_t>(s)];
      if (stat == NullStat::Ratio) {
        for (std::size_t i = 0; i < z.size(); ++i) x[i] = std::max(1.0 + o.homogeneous_cv * z[i], 1e-6);
        if (!(o.homogeneous_cv > 0)) std::sort(x.begin(), x.end());  // the map no longer keeps the order
      }
      const TwoSplit split = best_two_split_sorted(stat == NullStat::Ratio ? x : z);
      out->push_back(stat == NullStat::Explained ? split.explained : stat == NullStat::Gap ? split.gap : split.ratio);
    }
  } else {
    std::mt19937_64 rng(stat == NullStat::Gap ? o.seed + 1 : o.seed);
    std::normal_distribution<double> g(stat == NullStat::Ratio ? 1.0 : 0.0, stat == NullStat::Ratio ? o.homogeneous_cv : 1.0);
    KMeansOptions null_km = km;
    null_km.restarts = restarts;
    std::vector<double> x(static_cast<std::size_t>(n));
    for (int s = 0; s < o.null_samples; ++s) {
      for (double& v : x) v = stat == NullStat::Ratio ? std::max(g(rng), 1e-6) : g(rng);
      null_km.seed = rng();
      const KMeansResult r = kmeans_1d(x, null_km);
      out->push_back(stat == NullStat::Explained ? r.explained() : stat == NullStat::Gap ? group_gap(r) : group_ratio(r.centers, false));
    }
  }
  std::sort(out->begin(), out->end());
  if (nulls.size() >= kMaxNulls) nulls.clear();
  nulls.emplace(key, out);
  return out;
}

// (1 + #{null >= observed}) / (1 + draws).
double p_value_from(const std::vector<double>& sorted_null, double observed) {
  const auto at_least = sorted_null.end() - std::lower_bound(sorted_null.begin(), sorted_null.end(), observed);
  return (1.0 + static_cast<double>(at_least)) / (1.0 + static_cast<double>(sorted_null.size()));
}

}  // namespace

double bimodality_p_value(double explained, int n, const KMeansOptions& km, const ContrastOptions& o) {
  if (n < 3 || o.null_samples <= 0) return 1.0;
  return p_value_from(*null_distribution(NullStat::Explained, n, km, o), explained);
}

double gap_p_value(double gap, int n, const KMeansOptions& km, const ContrastOptions& o) {
  if (n < 3 || o.null_samples <= 0) return 1.0;
  return p_value_from(*null_distribution(NullStat::Gap, n, km, o), gap);
}

double homogeneous_ratio_p_value(double ratio, int n, bool, const KMeansOptions& km, const ContrastOptions& o) {
  if (n < 3 || o.null_samples <= 0) return 1.0;
  return p_value_from(*null_distribution(NullStat::Ratio, n, km, o), ratio);
}

Grouping group_points(const std::vector<double>& values, Feature feature, const KMeansOptions& km,
                      const ContrastOptions& co) {
  Grouping g;
  g.cluster_of.assign(values.size(), -1);
  g.cls.assign(values.size(), StiffnessClass::None);
  std::vector<double> x;
  std::vector<std::size_t> where;
  for (std::size_t i = 0; i < values.size(); ++i)
    if (std::isfinite(values[i]) && values[i] > 0) { x.push_back(values[i]); where.push_back(i); }
  const int n = static_cast<int>(x.size());
  if (n < co.min_points || n < 2) {
    g.status = GroupingStatus::TooFewPoints;
    g.message = std::to_string(n) + (n == 1 ? " point" : " points") + ": no grouping (need at least " +
                std::to_string(std::max(co.min_points, 2)) + ")";
    return g;
  }
  if (*std::max_element(x.begin(), x.end()) - *std::min_element(x.begin(), x.end()) <=
      1e-12 * std::abs(x[0])) {
    g.status = GroupingStatus::AllIdentical;
    g.message = "all " + std::to_string(n) + " points have the same " + std::string(to_string(feature)) + ": no contrast";
    return g;
  }
  g.clusters = kmeans_1d(x, km);
  for (std::size_t j = 0; j < where.size(); ++j) g.cluster_of[where[j]] = g.clusters.labels[j];
  g.explained = g.clusters.explained();
  const int k = static_cast<int>(g.clusters.centers.size());

  // Clusters from stiffest to softest.
  std::vector<int> order(static_cast<std::size_t>(k));
  std::iota(order.begin(), order.end(), 0);
  if (larger_is_stiffer(feature)) std::reverse(order.begin(), order.end());
  for (int c : order) {
    GroupStats s;
    s.cluster = c;
    s.size = g.clusters.sizes[static_cast<std::size_t>(c)];
    s.mean = g.clusters.centers[static_cast<std::size_t>(c)];
    double ss = 0;
    for (std::size_t j = 0; j < x.size(); ++j)
      if (g.clusters.labels[j] == c) ss += (x[j] - s.mean) * (x[j] - s.mean);
    s.sd = s.size > 1 ? std::sqrt(ss / (s.size - 1)) : 0.0;
    g.groups.push_back(s);
  }
  g.ratio = group_ratio(g.clusters.centers, larger_is_stiffer(feature));
  g.p_value = homogeneous_ratio_p_value(g.ratio, n, larger_is_stiffer(feature), km, co);
  ContrastOptions info = co;  // reported only, not decided on: fewer draws
  info.null_samples = std::max(100, co.null_samples / 4);
  g.bimodality_p = bimodality_p_value(g.explained, n, km, info);
  g.gap = group_gap(g.clusters);
  g.gap_p = gap_p_value(g.gap, n, km, co);
  ContrastOptions wide = co;
  wide.homogeneous_cv = co.homogeneous_cv * co.wide_cv_factor;
  g.wide_p_value = homogeneous_ratio_p_value(g.ratio, n, larger_is_stiffer(feature), km, wide);
  std::ostringstream msg;
  msg.imbue(std::locale::classic());
  msg.precision(3);
  msg << n << " points, " << k << " groups: ratio " << g.ratio << ", p " << g.p_value << " (H0: one tissue, CV "
      << co.homogeneous_cv << "); gap " << g.gap << " SD, p " << g.gap_p << " (H0: one group of any spread)";
  const bool ratio_ok = g.p_value < co.alpha && g.ratio >= co.min_ratio;
  const bool gap_ok = !co.require_gap || g.gap_p < co.gap_alpha || g.wide_p_value < co.alpha;
  const bool contrast = k >= 2 && ratio_ok && gap_ok;
  if (!contrast) {
    g.status = GroupingStatus::NoContrast;
    msg << ": no contrast ("
        << (g.p_value >= co.alpha ? "groups differ no more than one tissue's scatter"
            : g.ratio < co.min_ratio ? "group-mean ratio below the minimum"
                                     : "no evidence of two groups: the gap is what one tissue's scatter gives")
        << ")";
    g.message = msg.str();
    return g;
  }
  g.status = GroupingStatus::Contrast;
  msg << ": contrast";
  g.message = msg.str();
  const double softest_mean = g.groups.back().mean;
  std::vector<StiffnessClass> cls_of(static_cast<std::size_t>(k), StiffnessClass::Soft);
  bool first_stiff = true;
  for (std::size_t j = g.groups.size(); j-- > 0;) {  // from the softest towards the stiffest
    auto& s = g.groups[j];
    const double r = std::max(s.mean, softest_mean) / std::min(s.mean, softest_mean);
    s.cls = (j + 1 == g.groups.size() || r < co.min_ratio) ? StiffnessClass::Soft : StiffnessClass::Stiff;
    cls_of[static_cast<std::size_t>(s.cluster)] = s.cls;
    if (s.cls == StiffnessClass::Soft) g.soft_level = s.mean;
    if (s.cls == StiffnessClass::Stiff && first_stiff) { g.stiff_level = s.mean; first_stiff = false; }
  }
  for (std::size_t i = 0; i < values.size(); ++i)
    if (g.cluster_of[i] >= 0) g.cls[i] = cls_of[static_cast<std::size_t>(g.cluster_of[i])];
  return g;
}

}  // namespace palpation::stiffness

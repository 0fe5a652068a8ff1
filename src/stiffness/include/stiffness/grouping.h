#pragma once
// Grouping of palpated points by stiffness (thesis 2.5.2, Algorithms 2-3): k-means on one
// scalar feature per point, and the decision the thesis leaves out: whether there is any
// stiffness contrast at all (k-means always splits, fig. 2.29 case 4).

#include <cstdint>
#include <string>
#include <vector>

namespace palpation::stiffness {

struct KMeansOptions {
  int k = 2;                   // clusters (thesis: 2; a prior from pre-operative imaging may say more)
  int restarts = 8;            // k-means++ initialisations; the lowest within-cluster SS wins
  int max_iterations = 100;    // Lloyd iterations per restart
  std::uint64_t seed = 20250;  // fixed: the same points always give the same groups
};

struct KMeansResult {
  std::vector<int> labels;        // cluster per value, clusters numbered by ascending centre
  std::vector<double> centers;    // ascending
  std::vector<int> sizes;
  double within_ss = 0.0;
  double total_ss = 0.0;
  double explained() const { return total_ss > 0 ? 1.0 - within_ss / total_ss : 0.0; }  // R^2
};

// k-means++ seeding (D^2 sampling), Lloyd iterations, best of `restarts` (Algorithm 2).
// k is reduced to the number of distinct values when there are fewer.
KMeansResult kmeans_1d(const std::vector<double>& values, const KMeansOptions& options = {});

// DepthAtTarget: depth on the loading curve where the force crosses the target (thesis 2.6);
// it depends on the loading speed (the viscous term). DMax: the deepest indentation; it depends
// on the peak force. HcK: the fitted HC K. ElasticDepth: the deepest indentation carried to the
// target force along the elastic curve (issue 9): at the deepest point the speed is zero and the
// force is elastic, F = K x^n. HcDepth: (target / K)^(1/n) from the HC fit.
enum class Feature { DepthAtTarget, DMax, HcK, ElasticDepth, HcDepth };
const char* to_string(Feature f);           // "depth" | "dmax" | "hc_k" | "elastic_depth" | "hc_depth"
bool parse_feature(const std::string& name, Feature& out);
inline bool larger_is_stiffer(Feature f) { return f == Feature::HcK; }

// Contrast test (docs/stiffness.md): H0 = one tissue whose feature scatters with relative SD
// `homogeneous_cv` (operator force error, tracker noise, tissue variability). k-means splits
// such a sample too; contrast is called only when the observed soft/stiff group-mean ratio is
// larger than k-means produces under H0 with probability alpha, and at least min_ratio.
struct ContrastOptions {
  double alpha = 0.05;          // false-contrast rate allowed on homogeneous tissue
  double homogeneous_cv = 0.08; // relative SD of the feature on one tissue (depth: ~5% from +/-1 N at 8 N, plus tracking)
  double min_ratio = 1.15;      // and never call a group-mean ratio below this contrast
  int null_samples = 1000;      // Monte-Carlo draws of the H0 distribution
  int min_points = 4;           // fewer points: no grouping at all
  // Evidence for two groups, whatever the tissue's scatter (issue 9). Beyond the ratio test,
  // contrast needs either (a) a gap between the softest and the stiffest group mean, in pooled
  // within-group SDs, larger than k-means finds in one Gaussian sample of the same size (any
  // mean and spread) with probability gap_alpha, or (b) a ratio that even one tissue scattering
  // wide_cv_factor times homogeneous_cv gives with probability below alpha (few points show
  // little shape, but a ratio of 2 is no scatter). One tissue that scatters more than
  // homogeneous_cv says passes the ratio test, but neither of these.
  bool require_gap = true;
  double gap_alpha = 0.05;
  double wide_cv_factor = 2.0;
  std::uint64_t seed = 7;       // Monte-Carlo seed (deterministic decision)
};

enum class GroupingStatus { Contrast, NoContrast, TooFewPoints, AllIdentical };
const char* to_string(GroupingStatus s);

enum class StiffnessClass { None, Stiff, Soft };
const char* to_string(StiffnessClass c);  // "none" | "stiff" | "soft"

struct GroupStats {
  int cluster = 0;
  StiffnessClass cls = StiffnessClass::None;
  int size = 0;
  double mean = 0.0;      // feature mean
  double sd = 0.0;        // feature standard deviation
};

struct Grouping {
  GroupingStatus status = GroupingStatus::TooFewPoints;
  std::string message;                // one line: why (e.g. "1 point: no grouping")
  KMeansResult clusters;              // over the valid values
  std::vector<int> cluster_of;        // per input value, -1 where the value was not usable
  std::vector<StiffnessClass> cls;    // per input value; None unless status == Contrast
  std::vector<GroupStats> groups;     // per cluster, stiffest first
  double explained = 0.0;             // R^2 of the split
  double ratio = 1.0;                 // softest vs stiffest group mean, >= 1
  double soft_level = 0.0;            // with contrast: mean of the stiffest cluster labelled soft
  double stiff_level = 0.0;           // ... and of the softest cluster labelled stiff (the boundary lies half-way)
  double p_value = 1.0;               // P(ratio >= observed | H0 homogeneous tissue), the decision
  double bimodality_p = 1.0;          // P(R^2 >= observed | one Gaussian of any spread): scale-free, reported only
  double gap = 0.0;                   // |softest - stiffest group mean| / pooled within-group SD
  double gap_p = 1.0;                 // P(gap >= observed | one Gaussian of any spread): scale-free, decided on
  double wide_p_value = 1.0;          // P(ratio >= observed | one tissue of CV wide_cv_factor * homogeneous_cv)
  bool contrast() const { return status == GroupingStatus::Contrast; }
};

// Monte-Carlo p-value of the k-means R^2 of n values against one Gaussian group (scale-free).
double bimodality_p_value(double explained, int n, const KMeansOptions& km, const ContrastOptions& options);
// Gap of a k-means result: |last - first centre| / pooled within-cluster SD (dof n - k); infinite
// when the clusters have no spread but differ, 0 when undefined.
double group_gap(const KMeansResult& clusters);
// Monte-Carlo p-value of that gap for n values against one Gaussian group (scale-free).
double gap_p_value(double gap, int n, const KMeansOptions& km, const ContrastOptions& options);
// Monte-Carlo p-value of the group-mean ratio of n values against H0 (one Gaussian, relative SD cv).
double homogeneous_ratio_p_value(double ratio, int n, bool larger_is_stiffer, const KMeansOptions& km,
                                 const ContrastOptions& options);

// Groups the values (NaN = unusable point). Direction: for depth features the smaller mean is
// the stiffer group (Algorithm 3); for hc_k the larger. The test statistic is the ratio of the
// softest to the stiffest cluster mean. With k > 2 the softest cluster is healthy tissue, and so
// is every cluster within min_ratio of it (k larger than the number of stiffness levels splits
// the healthy tissue); the other clusters are stiff.
Grouping group_points(const std::vector<double>& values, Feature feature, const KMeansOptions& km = {},
                      const ContrastOptions& contrast = {});

}  // namespace palpation::stiffness

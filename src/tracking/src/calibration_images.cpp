#include "tracking/calibration_images.h"

#include <opencv2/imgcodecs.hpp>

#include <glob.h>

#include <algorithm>
#include <cctype>

namespace palpation::tracking {
namespace {

bool is_digit(char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; }

}  // namespace

bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (is_digit(a[i]) && is_digit(b[j])) {
      const std::size_t si = i, sj = j;
      while (i < a.size() && is_digit(a[i])) ++i;
      while (j < b.size() && is_digit(b[j])) ++j;
      // Compare by value: strip leading zeros, then longer is larger, then digit-wise.
      std::size_t zi = si, zj = sj;
      while (zi + 1 < i && a[zi] == '0') ++zi;
      while (zj + 1 < j && b[zj] == '0') ++zj;
      const std::size_t li = i - zi, lj = j - zj;
      if (li != lj) return li < lj;
      const int cmp = a.compare(zi, li, b, zj, lj);
      if (cmp != 0) return cmp < 0;
      // Same value: less padding first ("a1" < "a01"), so that the order stays strict.
      if ((i - si) != (j - sj)) return (i - si) < (j - sj);
      continue;
    }
    if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
    ++i;
    ++j;
  }
  return (a.size() - i) < (b.size() - j);
}

void natural_sort(std::vector<std::string>& names) { std::sort(names.begin(), names.end(), natural_less); }

Result<std::vector<std::string>> expand_glob(const std::string& pattern) {
  using R = Result<std::vector<std::string>>;
  if (pattern.empty()) return R::failure("empty file pattern");
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), GLOB_NOSORT, nullptr, &g);
  std::vector<std::string> files;
  if (rc == 0) {
    for (std::size_t k = 0; k < g.gl_pathc; ++k) files.emplace_back(g.gl_pathv[k]);
  }
  ::globfree(&g);
  if (rc == GLOB_NOMATCH || (rc == 0 && files.empty())) return R::failure("no file matches '" + pattern + "'");
  if (rc != 0) return R::failure("cannot expand '" + pattern + "' (read error or out of memory)");
  natural_sort(files);
  return files;
}

Result<std::vector<ImagePairPaths>> pair_image_globs(const std::string& left_pattern, const std::string& right_pattern) {
  using R = Result<std::vector<ImagePairPaths>>;
  auto left = expand_glob(left_pattern);
  if (!left) return R::failure("left images: " + left.error());
  auto right = expand_glob(right_pattern);
  if (!right) return R::failure("right images: " + right.error());
  if (left->size() != right->size())
    return R::failure("'" + left_pattern + "' matches " + std::to_string(left->size()) + " files but '" +
                      right_pattern + "' matches " + std::to_string(right->size()) + ": pairs are formed by order");
  std::vector<ImagePairPaths> pairs;
  for (std::size_t k = 0; k < left->size(); ++k) pairs.push_back({(*left)[k], (*right)[k]});
  return pairs;
}

Result<std::vector<StereoImagePair>> load_image_pairs(const std::vector<ImagePairPaths>& paths) {
  using R = Result<std::vector<StereoImagePair>>;
  std::vector<StereoImagePair> pairs;
  pairs.reserve(paths.size());
  for (const auto& p : paths) {
    StereoImagePair sp;
    const auto slash = p.left.find_last_of('/');
    sp.name = slash == std::string::npos ? p.left : p.left.substr(slash + 1);
    try {
      sp.left = cv::imread(p.left, cv::IMREAD_GRAYSCALE);
      sp.right = cv::imread(p.right, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
    }
    if (sp.left.empty()) return R::failure(p.left + ": not a readable image");
    if (sp.right.empty()) return R::failure(p.right + ": not a readable image");
    pairs.push_back(std::move(sp));
  }
  return pairs;
}

}  // namespace palpation::tracking

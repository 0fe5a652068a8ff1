#pragma once
// Finding calibration image pairs on disk: glob(3) expansion, natural ordering
// (left2 before left10) and pairing by order.

#include <core/result.h>
#include <tracking/calibration.h>

#include <string>
#include <utility>
#include <vector>

namespace palpation::tracking {

// Natural order: runs of digits compare by value ("left2" < "left10"), the rest byte-wise.
// Equal values with different zero padding ("a1" vs "a01") order by the padding, so this is
// a strict weak ordering.
bool natural_less(const std::string& a, const std::string& b);
void natural_sort(std::vector<std::string>& names);

// Files matching `pattern` (glob(3)), naturally sorted; no match is an error.
Result<std::vector<std::string>> expand_glob(const std::string& pattern);

struct ImagePairPaths {
  std::string left;
  std::string right;
};
// Expands both patterns and pairs the files by order; different counts are an error.
Result<std::vector<ImagePairPaths>> pair_image_globs(const std::string& left_pattern,
                                                     const std::string& right_pattern);

// Reads the pairs as 8-bit grey images; an unreadable file is an error naming it.
Result<std::vector<StereoImagePair>> load_image_pairs(const std::vector<ImagePairPaths>& paths);

}  // namespace palpation::tracking

#pragma once
// The most recent values of a measurement (a bounded ring, so memory stays flat over a long
// recording or replay) and their percentiles; shared by the recorder and the player.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace palpation::acquisition {

class RecentValues {
 public:
  explicit RecentValues(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 1)) {}

  void add(double x) {
    if (values_.size() < capacity_) values_.push_back(x);
    else values_[next_++ % capacity_] = x;
  }
  bool empty() const { return values_.empty(); }

  // The value at rank round(q (n - 1)) of the sorted window; NaN when empty.
  double percentile(double q) const {
    if (values_.empty()) return std::numeric_limits<double>::quiet_NaN();
    std::vector<double> v = values_;
    const auto k = static_cast<std::size_t>(
        std::min<double>(static_cast<double>(v.size() - 1), std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }

 private:
  std::size_t capacity_;
  std::vector<double> values_;
  std::size_t next_ = 0;
};

}  // namespace palpation::acquisition

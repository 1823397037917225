// Small numeric helpers shared by the commands and reports.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

namespace safed {

// The median of `values` (the mean of the two middle values for an even count); NaN when
// there are none.
inline double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t h = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + h, values.end());
  double m = values[h];
  if (values.size() % 2 == 0) m = 0.5 * (m + *std::max_element(values.begin(), values.begin() + h));
  return m;
}

// `value` as a JSON number, or null when it is NaN or infinite (JSON has no such numbers).
inline nlohmann::json FiniteOrNull(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

}  // namespace safed

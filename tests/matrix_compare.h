// CompareMatrices: a gtest assertion that two Eigen matrices have the same shape and agree
// entry by entry within an absolute tolerance, and says where they differ when they do not.
//
//   EXPECT_TRUE(CompareMatrices(actual, expected, 1e-12));
//
// On failure the message names the shapes, or the entry with the largest difference, its two
// values, the difference and how many entries are outside the tolerance. A NaN in either matrix
// is a difference (NaN is never within tolerance).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <sstream>

namespace safed::testing {

inline ::testing::AssertionResult CompareMatrices(const Eigen::MatrixXd& actual,
                                                  const Eigen::MatrixXd& expected,
                                                  double tolerance) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    return ::testing::AssertionFailure()
           << "shapes differ: " << actual.rows() << "x" << actual.cols() << " against "
           << expected.rows() << "x" << expected.cols();
  }
  Eigen::Index worst_row = -1, worst_col = -1, outside = 0;
  double worst = 0.0;
  for (Eigen::Index j = 0; j < actual.cols(); ++j) {
    for (Eigen::Index i = 0; i < actual.rows(); ++i) {
      const double difference = std::abs(actual(i, j) - expected(i, j));
      const bool within = difference <= tolerance;  // false for NaN
      if (within) continue;
      ++outside;
      if (worst_row < 0 || !(difference <= worst)) {
        worst = difference;
        worst_row = i;
        worst_col = j;
      }
    }
  }
  if (outside == 0) return ::testing::AssertionSuccess();
  std::ostringstream message;
  message.precision(17);
  message << outside << " of " << actual.size() << " entries differ by more than " << tolerance
          << "; the largest at (" << worst_row << ", " << worst_col
          << "): " << actual(worst_row, worst_col) << " against " << expected(worst_row, worst_col)
          << " (difference " << worst << ")";
  return ::testing::AssertionFailure() << message.str();
}

}  // namespace safed::testing

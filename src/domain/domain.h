// The trusted domain D = D_x x D_u (docs/method.md, item 3): all guarantees hold only
// inside it. Each factor is a Region: a hyper-rectangle, or a union of equal-radius balls
// around points (a subset of the training data), with the radius from the 90th-percentile
// rule (the 90th percentile of the distance from each validation point to its nearest
// training point).
//
// Membership of a union of balls uses a KD-tree (nanoflann, exact nearest neighbour).
// Ball-in-region B(c, r) subset R: exact for a box (c - r >= lower and c + r <= upper); for a
// union of balls the sound test "inside one ball": ||c - p_i|| + r <= radius for some i
// (a ball covered only by several balls together is reported outside: conservative, never
// wrongly inside). Sampling: uniform in a box; for a union, a centre chosen uniformly, then a
// point uniform in its ball, which has positive density everywhere on the union.
//
// Thread safety: a Region is immutable after construction; const methods are reentrant.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "common/rng.h"

namespace safed {

class Region {
 public:
  // A box; throws InputError unless lower <= upper elementwise, both finite, same size.
  static Region MakeBox(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);
  // A union of balls of `radius` around the rows of `centers` (N x d, N >= 1).
  static Region MakeBallUnion(const Eigen::MatrixXd& centers, double radius);

  Region(Region&&) noexcept;
  Region& operator=(Region&&) noexcept;
  ~Region();

  bool is_box() const;
  int dim() const;
  // The region's bounding box (a box's own bounds; a ball union's centres' box widened by r).
  Eigen::VectorXd bounding_lower() const;
  Eigen::VectorXd bounding_upper() const;
  const Eigen::VectorXd& lower() const;  // box only (or the centres' bounding box)
  const Eigen::VectorXd& upper() const;
  const Eigen::MatrixXd& centers() const;  // ball union only
  double radius() const;                   // ball union only

  bool Contains(const Eigen::VectorXd& p) const;
  // Sound test of B(c, r) subset region (exact for a box).
  bool ContainsBall(const Eigen::VectorXd& c, double r) const;
  // Distance from p to the nearest centre (ball union only).
  double NearestCenterDistance(const Eigen::VectorXd& p) const;
  Eigen::VectorXd Sample(Rng& rng) const;

  // JSON form, for certificates: {"kind": "box", "lower": [...], "upper": [...]} or
  // {"kind": "ball_union", "radius": r, "centers": [[...], ...]}.
  nlohmann::json ToJson() const;
  static Region FromJson(const nlohmann::json& j, const std::string& where);

 private:
  struct Impl;
  explicit Region(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The 90th-percentile rule: the `quantile` (0.9) empirical quantile of the distance from each
// row of `validation` to its nearest row of `training`.
double PercentileRadius(const Eigen::MatrixXd& training, const Eigen::MatrixXd& validation,
                        double quantile = 0.9);

struct TrustedDomain {
  Region x;
  Region u;
  bool Contains(const Eigen::VectorXd& x_point, const Eigen::VectorXd& u_point) const {
    return x.Contains(x_point) && u.Contains(u_point);
  }
};

}  // namespace safed

// Trusted domain: KD-tree membership against brute force, soundness of the ball-in-domain
// test, sampling support, the percentile rule, JSON round trip.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "domain/domain.h"

namespace safed {
namespace {

Eigen::MatrixXd RandomPoints(int n, int d, double lo, double hi, Rng& rng) {
  return Eigen::MatrixXd::NullaryExpr(n, d, [&]() { return rng.Uniform(lo, hi); });
}

double BruteNearest(const Eigen::MatrixXd& centers, const Eigen::VectorXd& p) {
  return (centers.rowwise() - p.transpose()).rowwise().norm().minCoeff();
}

TEST(Region, BoxMembershipAndBallTestAreExact) {
  const Region box = Region::MakeBox(Eigen::Vector2d(-1, 0), Eigen::Vector2d(1, 2));
  EXPECT_TRUE(box.Contains(Eigen::Vector2d(1, 2)));
  EXPECT_FALSE(box.Contains(Eigen::Vector2d(1.0000001, 1)));
  EXPECT_TRUE(box.ContainsBall(Eigen::Vector2d(0, 1), 1.0));
  EXPECT_FALSE(box.ContainsBall(Eigen::Vector2d(0, 1), 1.0 + 1e-12));
  EXPECT_FALSE(box.ContainsBall(Eigen::Vector2d(0.5, 1), 0.6));
  EXPECT_THROW(Region::MakeBox(Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1)), InputError);
}

TEST(Region, BallUnionMembershipMatchesBruteForce) {
  Rng rng(1);
  const Eigen::MatrixXd centers = RandomPoints(500, 5, -2, 2, rng);
  const Region region = Region::MakeBallUnion(centers, 0.6);
  int inside = 0;
  for (int q = 0; q < 5000; ++q) {
    const Eigen::VectorXd p = RandomPoints(1, 5, -2.5, 2.5, rng).row(0).transpose();
    const double brute = BruteNearest(centers, p);
    EXPECT_NEAR(region.NearestCenterDistance(p), brute, 1e-12);
    EXPECT_EQ(region.Contains(p), brute <= 0.6);
    inside += brute <= 0.6;
  }
  EXPECT_GT(inside, 100);  // the test exercises both answers
  EXPECT_LT(inside, 4900);
}

TEST(Region, BallInUnionIsSound) {
  // Whenever ContainsBall says yes, every sampled point of the ball is in the union.
  Rng rng(2);
  const Region region = Region::MakeBallUnion(RandomPoints(200, 3, -1, 1, rng), 0.4);
  int accepted = 0;
  for (int q = 0; q < 2000; ++q) {
    const Eigen::VectorXd c = RandomPoints(1, 3, -1, 1, rng).row(0).transpose();
    const double r = rng.Uniform(0.0, 0.4);
    if (!region.ContainsBall(c, r)) continue;
    ++accepted;
    for (int s = 0; s < 50; ++s) {
      Eigen::VectorXd d = RandomPoints(1, 3, -1, 1, rng).row(0).transpose();
      d *= rng.Uniform01() * r / std::max(d.norm(), 1e-300);
      ASSERT_TRUE(region.Contains(c + d));
    }
  }
  EXPECT_GT(accepted, 50);
}

TEST(Region, SamplesCoverEveryBallAndStayInside) {
  Rng rng(3);
  const Eigen::MatrixXd centers = RandomPoints(20, 4, -3, 3, rng);
  const Region region = Region::MakeBallUnion(centers, 0.5);
  std::vector<int> hits(20, 0);
  for (int s = 0; s < 20000; ++s) {
    const Eigen::VectorXd p = region.Sample(rng);
    ASSERT_TRUE(region.Contains(p));
    for (int k = 0; k < 20; ++k) hits[k] += (centers.row(k).transpose() - p).norm() <= 0.5;
  }
  // Each ball gets at least its own 1/20 share (1000 expected): far above 0.
  for (int k = 0; k < 20; ++k) EXPECT_GT(hits[k], 700) << k;
}

TEST(Domain, PercentileRadiusMatchesBruteForce) {
  Rng rng(4);
  const Eigen::MatrixXd train = RandomPoints(300, 3, 0, 1, rng),
                        val = RandomPoints(101, 3, 0, 1, rng);
  std::vector<double> d;
  for (int i = 0; i < val.rows(); ++i) d.push_back(BruteNearest(train, val.row(i).transpose()));
  std::sort(d.begin(), d.end());
  EXPECT_NEAR(PercentileRadius(train, val, 0.9), d[90], 1e-12);  // ceil(0.9 * 101) = 91st
  EXPECT_THROW(PercentileRadius(train, RandomPoints(5, 2, 0, 1, rng)), InputError);
}

TEST(Domain, JsonRoundTrip) {
  Rng rng(5);
  const Region a = Region::MakeBallUnion(RandomPoints(7, 2, -1, 1, rng), 0.3);
  const Region b = Region::FromJson(a.ToJson(), "test");
  EXPECT_EQ(b.centers(), a.centers());
  EXPECT_EQ(b.radius(), 0.3);
  const Region box = Region::FromJson(
      Region::MakeBox(Eigen::Vector2d(-1, -2), Eigen::Vector2d(1, 2)).ToJson(), "test");
  EXPECT_TRUE(box.is_box());
  EXPECT_EQ(box.upper(), Eigen::Vector2d(1, 2));
  EXPECT_THROW(Region::FromJson({{"kind", "sphere"}}, "test"), InputError);
  const TrustedDomain d{
      Region::MakeBox(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1)),
      Region::MakeBox(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))};
  EXPECT_TRUE(d.Contains(Eigen::Vector2d(0.5, 0.5), Eigen::VectorXd::Zero(1)));
  EXPECT_FALSE(d.Contains(Eigen::Vector2d(0.5, 0.5), Eigen::VectorXd::Constant(1, 2)));
}

}  // namespace
}  // namespace safed

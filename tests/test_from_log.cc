// A log to a dataset: the Savitzky-Golay derivative against polynomials and a known signal,
// angles unwrapped across the window, segments, the dependence figures on independent and
// clustered noise, and every bad-input path.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common/csv.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "datasets/dataset.h"
#include "datasets/from_log.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

SystemDescription OneAngle() {
  SystemDescription d;
  d.name = "spinner";
  d.states = {{"p", "m", false}, {"heading", "rad", true}};
  d.inputs = {{"u", "1", false}};
  d.data_domain = {Eigen::Vector2d(-10, -kPi), Eigen::Vector2d(10, kPi)};
  d.input_set = {Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1)};
  return d;
}

// p = sin(t) + noise, heading = wrap(3 t): derivatives cos(t) and 3.
std::string Log(int rows, double dt, double noise, Rng* rng, int segments = 1) {
  std::string csv = "t,p,heading,u,segment\n";
  for (int s = 0; s < segments; ++s) {
    for (int r = 0; r < rows; ++r) {
      const double t = r * dt;
      const double e = noise * (2 * rng->Uniform01() - 1);
      const double h = std::remainder(3 * t, 2 * kPi);
      csv += FormatDouble(t) + "," + FormatDouble(std::sin(t) + e) + "," + FormatDouble(h) +
             ",0.5," + std::to_string(s) + "\n";
    }
  }
  return csv;
}

TEST(SavitzkyGolay, ExactForPolynomialsUpToItsOrder) {
  // The classic 5-point quadratic derivative: (-2, -1, 0, 1, 2) / 10.
  const Eigen::VectorXd c5 = SavitzkyGolayDerivativeWeights(5, 2);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(c5[k], (k - 2) / 10.0, 1e-14);
  for (int order = 1; order <= 4; ++order) {
    const Eigen::VectorXd c = SavitzkyGolayDerivativeWeights(11, order);
    for (int degree = 0; degree <= order; ++degree) {
      double d = 0.0;  // derivative at 0 of k^degree, from the weights
      for (int k = -5; k <= 5; ++k) d += c[k + 5] * std::pow(static_cast<double>(k), degree);
      EXPECT_NEAR(d, degree == 1 ? 1.0 : 0.0, 1e-12) << order << " " << degree;
    }
  }
  const Eigen::MatrixXd r = SavitzkyGolayResidualMap(7, 2);
  Eigen::VectorXd quad(7);
  for (int k = -3; k <= 3; ++k) quad[k + 3] = 1.0 + 2.0 * k - 0.5 * k * k;
  EXPECT_LT((r * quad).norm(), 1e-12);  // a quadratic fits exactly
}

TEST(FromLog, DerivativesOfAKnownSignalAndAnAngleAcrossTheWrap) {
  const std::string path = ::testing::TempDir() + "/safed_log_known.csv";
  Rng rng(1);
  WriteFileAtomic(path, Log(4000, 0.01, 0.0, &rng, 2));
  FromLogSummary s;
  const GeneratedDataset data = DatasetFromLog(path, OneAngle(), FromLogOptions{}, &s);
  EXPECT_EQ(s.segments, 2);
  EXPECT_EQ(s.log_rows, 8000);
  EXPECT_DOUBLE_EQ(s.sample_period_s, 0.01);
  WriteDataset(data, path + ".out.csv");
  const Dataset d = ReadDataset(path + ".out.csv", OneAngle());
  ASSERT_EQ(d.size(), 2 * ((4000 - 11) / 11 + 1));
  // The weights are k / sum k^2 (the odd part of the quadratic fit), so the estimate of a
  // smooth signal's derivative is f' + f''' dt^2 sum k^4 / (6 sum k^2) + O(dt^4): with
  // |sin'''| <= 1 the bias is at most dt^2 1958 / 660 (k = -5..5).
  const double bias = 0.01 * 0.01 * 1958.0 / 660.0;
  for (Eigen::Index r = 0; r < d.size(); ++r) {
    EXPECT_NEAR(d.xdot(r, 0), std::cos(d.t_s[r]), bias * 1.001 + 1e-9) << r;
    EXPECT_NEAR(d.xdot(r, 1), 3.0, 1e-9) << r;  // wraps every 2.1 s, inside many windows
  }
  EXPECT_EQ(d.traj.back(), 1);
  EXPECT_EQ(data.manifest["differentiation"]["window"], 11);
  EXPECT_EQ(data.manifest["mode"], "log");
}

TEST(FromLog, ExtremalIndexNearOneForIndependentNoiseAndHalfForPairedBursts) {
  const std::string path = ::testing::TempDir() + "/safed_log_noise.csv";
  Rng rng(2);
  WriteFileAtomic(path, Log(40000, 0.01, 0.01, &rng));
  FromLogSummary s;
  DatasetFromLog(path, OneAngle(), FromLogOptions{}, &s);
  EXPECT_GT(s.extremal_index, 0.8);
  EXPECT_GT(s.exceedances, 100);
  // Bursts: the noise is 10 times larger over 22 consecutive samples (two kept windows) in
  // blocks chosen at random, so large proxies come in pairs: the extremal index is near 1/2.
  std::string csv = "t,p,heading,u\n";
  bool burst = false;
  for (int r = 0; r < 40000; ++r) {
    if (r % 22 == 0) burst = rng.Uniform01() < 1.0 / 15;  // blocks at random (geometric gaps)
    const double e = (burst ? 0.1 : 0.01) * (2 * rng.Uniform01() - 1);
    csv += FormatDouble(r * 0.01) + "," + FormatDouble(std::sin(r * 0.01) + e) + ",0,0\n";
  }
  WriteFileAtomic(path, csv);
  DatasetFromLog(path, OneAngle(), FromLogOptions{}, &s);
  EXPECT_LT(s.extremal_index, 0.7);
}

TEST(FromLog, BadInputIsLocated) {
  const std::string path = ::testing::TempDir() + "/safed_log_bad.csv";
  FromLogSummary s;
  const auto expect = [&](const std::string& csv, const std::string& problem,
                          const std::string& location, FromLogOptions o = {}) {
    WriteFileAtomic(path, csv);
    try {
      DatasetFromLog(path, OneAngle(), o, &s);
      ADD_FAILURE() << "accepted " << csv.substr(0, 40);
    } catch (const InputError& e) {
      EXPECT_NE(e.problem().find(problem), std::string::npos) << e.what();
      EXPECT_EQ(e.location(), location) << e.what();
    }
  };
  std::string ok = "t,p,heading,u\n";
  for (int r = 0; r < 40; ++r) ok += FormatDouble(r * 0.1) + ",0,0,0\n";
  expect("t,p,u\n0,0,0\n", "missing column 'heading'", path + ":1");
  expect("t,p,heading,u,speed\n0,0,0,0,0\n", "column 'speed' is not t, segment",
         path + ":1: column 5");
  expect("t,p,heading,u\n0,0,0,0\n0.1,0,0,0\n0.3,0,0,0\n", "the log must be uniformly sampled",
         path + ":4");
  expect("t,p,heading,u,segment\n0,0,0,0,0\n0.1,0,0,0,1\n0.2,0,0,0,0\n",
         "segments must be contiguous", path + ":4");
  expect("t,p,heading,u,segment\n0,0,0,0,-1\n0.1,0,0,0,-1\n", "non-negative integer", path + ":2");
  expect("t,p,heading,u\n0,0,0,0\n0,0,0,0\n", "t must increase", path + ":3");
  FromLogOptions even;
  even.window = 10;
  expect(ok, "--window must be odd", "from-log options", even);
  FromLogOptions overlap;
  overlap.every = 5;
  expect(ok, "--every must be >= --window", "from-log options", overlap);
  FromLogOptions high;
  high.order = 11;
  expect(ok, "--order must be in [1, window - 2]", "from-log options", high);
  high.order = 10;  // interpolates: the noise proxy would vanish
  expect(ok, "--order must be in [1, window - 2]", "from-log options", high);
  expect("t,p,heading,u\n0,0,0,0\n0.1,0,0,0\n", "it needs at least 2", path);
}

// A log without noise on any state gives no noise proxy: the dependence cannot be measured,
// and the command says so instead of passing.
TEST(FromLog, NoNoiseMeansTheDependenceIsUndetermined) {
  const std::string path = ::testing::TempDir() + "/safed_log_exact.csv";
  std::string csv = "t,p,heading,u\n";
  for (int r = 0; r < 2000; ++r)
    csv += FormatDouble(1.7e9 + r * 0.02) + "," + FormatDouble(0.3 * r * 0.02) + ",0,0\n";
  WriteFileAtomic(path, csv);  // also: epoch timestamps pass the uniform-period check
  FromLogSummary s;
  EXPECT_THROW(DatasetFromLog(path, OneAngle(), FromLogOptions{}, &s), CheckRefused);
}

}  // namespace
}  // namespace safed

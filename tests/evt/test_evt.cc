// EVT engine (verify/evt): likelihood derivatives, fits against scipy, exact KS against scipy,
// bound rules, confidence composition, and a fast fixed-seed subset of the calibration study.
#include <glog/logging.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "common/confidence.h"
#include "common/error.h"
#include "common/rng.h"
#include "verify/evt/calibration.h"
#include "verify/evt/endpoint_bound.h"
#include "verify/evt/gev.h"
#include "verify/evt/gev_fit.h"
#include "verify/evt/gof.h"
#include "verify/evt/ks.h"

namespace safed::evt {
namespace {

constexpr double kDerivativeRelTol = 1e-6;  // analytic vs central differences
constexpr double kKsTol = 1e-8;             // the KS agreement with scipy
constexpr double kLoglikSlack = 1e-7;       // our optimum may not be below scipy's by more

const std::string kDataDir = SAFED_EVT_TEST_DATA;  // tests/evt/data
const std::string kScipyScript = SAFED_EVT_SCIPY_SCRIPT;

std::vector<double> LoadValues(const std::string& name) {
  std::ifstream in(kDataDir + "/" + name + ".txt");
  std::vector<double> v;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    v.push_back(std::stod(line));
  }
  return v;
}

// Runs the scipy reference script; false when scipy (or /usr/bin/python3) is absent.
bool RunScipy(const std::string& args, std::string* out) {
  const std::string tmp = ::testing::TempDir() + "/evt_scipy_" +
                          ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::string cmd =
      "/usr/bin/python3 " + kScipyScript + " " + args + " >" + tmp + " 2>/dev/null";
  const int status = std::system(cmd.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return false;
  std::ifstream in(tmp);
  std::stringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return true;
}

bool ScipyAvailable() {
  static const bool available =
      std::system("/usr/bin/python3 -c 'import scipy' >/dev/null 2>&1") == 0;
  return available;
}

// ---- likelihood ------------------------------------------------------------------------------

std::vector<double> SampleGev(const GevParams& p, int n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<double> z(n);
  for (auto& v : z) v = GevQuantile(p, 0.001 + 0.998 * rng.Uniform01());
  return z;
}

TEST(GevLikelihood, GradientAndHessianMatchFiniteDifferences) {
  const std::vector<GevParams> points = {{0.1, 1.2, -0.3},  {0.0, 0.8, 0.25},  {0.2, 1.0, 1e-9},
                                         {-0.1, 1.1, 0.02}, {0.05, 0.9, -0.8}, {0.0, 1.0, -0.04}};
  for (const GevParams& at : points) {
    const std::vector<double> z = SampleGev(at, 200, 7);
    double f;
    Vec3 g;
    Mat3 h;
    ASSERT_TRUE(GevNegLogLik(z, at, &f, &g, &h)) << at.xi;
    for (int j = 0; j < 3; ++j) {
      const double step = 1e-6;
      GevParams lo = at, hi = at;
      double* plo = j == 0 ? &lo.mu : j == 1 ? &lo.sigma : &lo.xi;
      double* phi = j == 0 ? &hi.mu : j == 1 ? &hi.sigma : &hi.xi;
      *plo -= step;
      *phi += step;
      double flo, fhi;
      Vec3 glo, ghi;
      ASSERT_TRUE(GevNegLogLik(z, lo, &flo, &glo, nullptr));
      ASSERT_TRUE(GevNegLogLik(z, hi, &fhi, &ghi, nullptr));
      const double fd = (fhi - flo) / (2 * step);
      EXPECT_NEAR(g[j], fd, kDerivativeRelTol * (1.0 + std::fabs(fd)))
          << "grad " << j << " xi " << at.xi;
      for (int i = 0; i < 3; ++i) {
        const double fdh = (ghi[i] - glo[i]) / (2 * step);
        EXPECT_NEAR(h[i][j], fdh, kDerivativeRelTol * (1.0 + std::fabs(fdh)))
            << "hess " << i << j << " xi " << at.xi;
      }
    }
  }
}

TEST(GevLikelihood, SmoothThroughGumbel) {
  const std::vector<double> z = SampleGev({0.0, 1.0, 0.0}, 300, 3);
  double gumbel = 0.0;  // Coles 2001 eq. 3.8
  for (double v : z) gumbel += v + std::exp(-v);
  double f0, fp, fm;
  ASSERT_TRUE(GevNegLogLik(z, {0.0, 1.0, 0.0}, &f0, nullptr, nullptr));
  ASSERT_TRUE(GevNegLogLik(z, {0.0, 1.0, 1e-12}, &fp, nullptr, nullptr));
  ASSERT_TRUE(GevNegLogLik(z, {0.0, 1.0, -1e-12}, &fm, nullptr, nullptr));
  EXPECT_NEAR(f0, gumbel, 1e-9 * gumbel);
  EXPECT_NEAR(fp, gumbel, 1e-9 * gumbel);
  EXPECT_NEAR(fm, gumbel, 1e-9 * gumbel);
  // Either side of the series switch (|xi y| = 0.05) agrees.
  double fa, fb;
  ASSERT_TRUE(GevNegLogLik(z, {0.0, 1.0, 0.0049999}, &fa, nullptr, nullptr));
  ASSERT_TRUE(GevNegLogLik(z, {0.0, 1.0, 0.0050001}, &fb, nullptr, nullptr));
  EXPECT_NEAR(fa, fb, 1e-4);
}

TEST(GevDistribution, QuantileInvertsCdfAndEndpoint) {
  for (const GevParams p :
       {GevParams{1.0, 2.0, -0.5}, GevParams{0.0, 1.0, 0.0}, GevParams{-1.0, 0.5, 0.3}}) {
    for (double q : {0.001, 0.1, 0.5, 0.9, 0.999}) {
      EXPECT_NEAR(GevCdf(p, GevQuantile(p, q)), q, 1e-12);
    }
  }
  const GevParams b{1.0, 2.0, -0.5};
  EXPECT_DOUBLE_EQ(b.UpperEndpoint(), 5.0);
  EXPECT_EQ(GevCdf(b, 5.5), 1.0);
  EXPECT_TRUE(std::isinf(GevParams{0, 1, 0.1}.UpperEndpoint()));
}

TEST(BatchMaxima, DropsAndReportsTheRemainder) {
  const BatchMaxima bm = ComputeBatchMaxima({1, 5, 2, 7, 3, 3, 9}, 3);
  ASSERT_EQ(bm.maxima.size(), 2u);
  EXPECT_EQ(bm.maxima[0], 5);
  EXPECT_EQ(bm.maxima[1], 7);
  EXPECT_EQ(bm.num_dropped, 1u);
  EXPECT_THROW(ComputeBatchMaxima({1, 2}, 0), InputError);
  EXPECT_THROW(ComputeBatchMaxima({1, 2}, 3), InputError);
}

// ---- fits against scipy ----------------------------------------------------------------------

struct Reference {
  const char* name;
  double xi, mu, sigma, loglik;               // scipy genextreme.fit (xi = -c) and its loglik
  double ks_mu, ks_sigma, ks_xi, ks_d, ks_p;  // scipy kstest(exact) against this fixed GEV
};
// Recorded with scipy 1.10.1 (Debian 12 python3-scipy) by tests/evt/scipy_reference.py.
const Reference kReferences[] = {
    {"uniform_max100_m200", -0.93834692715474, 0.98994938309091896, 0.0093774294769586215,
     726.45413798902041, 0.9899, 0.0094, -0.938, 0.050093476090748934, 0.67803632332253527},
    {"triangular_max50_m100", -0.4996837169467484, 0.90270603725235676, 0.048367267828320973,
     174.59931348404919, 0.9027, 0.0484, -0.5, 0.071709858067313781, 0.65581229636527405},
    {"normal_max50_m300", -0.13751106940521168, 2.0318055829275239, 0.4300578340371411,
     -194.45963165645628, 2.0318, 0.4301, -0.138, 0.036053871790467651, 0.81666807209300196},
    {"lognormal_max20_m150", 0.26270792714567981, 5.0922901000838383, 2.1393480772449909,
     -373.29480443882596, 5.0923, 2.1393, 0.263, 0.036263793592936744, 0.985153433491188},
    {"beta13_max10_m50", -0.4862974573493124, 0.55607338131858475, 0.15388903853230831,
     28.64282872415345, 0.5561, 0.1539, -0.486, 0.084441548570766412, 0.83861351739782808},
};

TEST(GevFit, LoglikAtLeastScipysRecorded) {
  for (const Reference& r : kReferences) {
    const std::vector<double> z = LoadValues(r.name);
    ASSERT_GE(z.size(), 50u) << r.name;
    const GevFitSummary fit = FitGev(z);
    EXPECT_NE(fit.status, FitStatus::kFailed) << r.name << ": " << fit.BriefReport();
    EXPECT_GE(fit.loglik, r.loglik - kLoglikSlack) << r.name << ": " << fit.BriefReport();
    // And our log-likelihood function agrees with scipy's at scipy's optimum.
    double nll;
    ASSERT_TRUE(GevNegLogLik(z, {r.mu, r.sigma, r.xi}, &nll, nullptr, nullptr)) << r.name;
    EXPECT_NEAR(-nll, r.loglik, 1e-9 * (1 + std::fabs(r.loglik))) << r.name;
    if (fit.status == FitStatus::kConverged) {
      EXPECT_GT(fit.min_information_eigenvalue, 0.0);
      EXPECT_LT(fit.max_scaled_gradient, 1e-5);
      EXPECT_TRUE(std::isfinite(fit.se[2]) && fit.se[2] > 0) << r.name;
    }
  }
}

// A library call changes no process-wide state: the fit leaves glog's threshold as it was
// (only an application's main raises it, QuietSolverWarnings).
TEST(GevFit, LeavesTheLoggingThresholdAlone) {
  const int before = FLAGS_minloglevel;
  FLAGS_minloglevel = 0;
  (void)FitGev(LoadValues(kReferences[0].name));
  EXPECT_EQ(FLAGS_minloglevel, 0);
  QuietSolverWarnings();
  EXPECT_EQ(FLAGS_minloglevel, google::GLOG_ERROR);
  FLAGS_minloglevel = before;
}

TEST(GevFit, LoglikAtLeastScipysLive) {
  if (!ScipyAvailable()) GTEST_SKIP() << "/usr/bin/python3 has no scipy";
  // The recorded sets plus fresh ones drawn here.
  std::vector<std::pair<std::string, std::vector<double>>> sets;
  for (const Reference& r : kReferences) sets.push_back({r.name, LoadValues(r.name)});
  const std::vector<std::string> dists = {"uniform", "triangular", "truncnorm", "paper"};
  for (std::size_t i = 0; i < dists.size(); ++i) {
    const TestDistribution& d = FindCalibrationDistribution(dists[i]);
    Rng rng(100 + i);
    std::vector<double> z(120);
    for (auto& v : z) {
      v = -HUGE_VAL;
      for (int k = 0; k < 50; ++k) v = std::max(v, d.sample(rng));
    }
    sets.push_back({dists[i], z});
  }
  for (const auto& [name, z] : sets) {
    const std::string file = ::testing::TempDir() + "/evt_live_" + name + ".txt";
    {
      std::ofstream out(file);
      out.precision(17);
      for (double v : z) out << v << "\n";
    }
    std::string text;
    ASSERT_TRUE(RunScipy("fit " + file, &text)) << name;
    std::istringstream in(text);
    double c, loc, scale, ll;
    in >> c >> loc >> scale >> ll;
    const GevFitSummary fit = FitGev(z);
    if (-c < -1.0) {
      // scipy stopped at a stationary point with xi < -1, where the likelihood is unbounded
      // (no MLE exists; gev_fit.h). The fit here is restricted to xi >= -1 and must then sit
      // on that face; the log-likelihood comparison is not meaningful.
      EXPECT_EQ(fit.status, FitStatus::kBoundary) << name << ": scipy xi " << -c;
      continue;
    }
    if (std::isfinite(ll)) {
      EXPECT_GE(fit.loglik, ll - kLoglikSlack) << name << ": " << fit.BriefReport();
    }
  }
}

// ---- KS ----------------------------------------------------------------------------------------

struct KsReference {
  std::size_t n;
  double d, sf;
};
// scipy 1.10.1 stats.kstwo.sf(d, n): every branch of Simard-L'Ecuyer's switching.
const KsReference kKsReferences[] = {
    {5, 0.2449489742783178, 0.8598890846719871},
    {5, 0.37416573867739411, 0.38531435784175749},
    {5, 0.44721359549995793, 0.19951883851095398},
    {5, 0.63245553203367588, 0.018398335644137166},
    {5, 0.7745966692414834, 0.0011669006397307495},
    {5, 0.13999999999999999, 0.99960678400000003},
    {5, 0.59999999999999998, 0.03008000000000001},
    {5, 0.90000000000000002, 1.9999999999999978e-05},
    {50, 0.077459666924148338, 0.9023745598590861},
    {50, 0.11832159566199231, 0.45140109792248462},
    {50, 0.1414213562373095, 0.24581239735690597},
    {50, 0.20000000000000001, 0.031438777769532411},
    {50, 0.2449489742783178, 0.0039741765486006608},
    {50, 0.31622776601683794, 6.057104770814621e-05},
    {50, 0.44721359549995793, 1.2224404124387614e-09},
    {50, 0.013999999999999999, 1},
    {50, 0.59999999999999998, 9.6340704561423735e-18},
    {50, 0.98999999999999999, 2.0000000000000889e-100},
    {140, 0.046291004988627572, 0.91134516229010631},
    {140, 0.070710678118654752, 0.46474842770015451},
    {140, 0.084515425472851652, 0.25530484459737574},
    {140, 0.11952286093343936, 0.033600066271371819},
    {140, 0.14638501094227999, 0.0044082186361372516},
    {140, 0.1889822365046136, 7.4936478353592714e-05},
    {140, 0.2672612419124244, 2.5530277336990535e-09},
    {140, 0.0050000000000000001, 1},
    {140, 0.59999999999999998, 1.0052268370224967e-48},
    {140, 0.99642857142857144, 0},
    {141, 0.046126560401444257, 0.91139318942868686},
    {141, 0.070459484862523639, 0.46481868429715278},
    {141, 0.08421519210665189, 0.25535449272156752},
    {141, 0.11909826683508273, 0.033611778397459768},
    {141, 0.14586499149789456, 0.0044103835122001585},
    {141, 0.18831089428867737, 7.5006148720810738e-05},
    {141, 0.26631182064565373, 2.5603540848961868e-09},
    {141, 0.0049645390070921979, 1},
    {141, 0.59999999999999998, 4.5501544157596819e-49},
    {141, 0.99645390070921991, 0},
    {1000, 0.017320508075688773, 0.91989876160458184},
    {1000, 0.026457513110645904, 0.4777422207351657},
    {1000, 0.031622776601683791, 0.26440924219031769},
    {1000, 0.044721359549995794, 0.035522911132520818},
    {1000, 0.054772255750516613, 0.0047668525027672187},
    {1000, 0.070710678118654752, 8.5844316989190539e-05},
    {1000, 0.10000000000000001, 3.7036870968177108e-09},
    {1000, 0.00069999999999999999, 1},
    {1000, 0.59999999999999998, 0},
    {1000, 0.99950000000000006, 0},
    {20000, 0.0038729833462074169, 0.92392209012265414},
    {20000, 0.0059160797830996158, 0.48398206966667956},
    {20000, 0.0070710678118654753, 0.26873939434518745},
    {20000, 0.01, 0.036386039052487273},
    {20000, 0.012247448713915889, 0.0049165339772130959},
    {20000, 0.015811388300841896, 8.9807772441235584e-05},
    {20000, 0.022360679774997897, 4.0531852398507291e-09},
    {20000, 3.4999999999999997e-05, 1},
    {20000, 0.59999999999999998, 0},
    {20000, 0.99997499999999995, 0},
    {200000, 0.0012247448713915891, 0.9247175131231451},
    {200000, 0.0018708286933869706, 0.48522723275154245},
    {200000, 0.0022360679774997899, 0.26960048392038671},
    {200000, 0.0031622776601683794, 0.03655374779187226},
    {200000, 0.0038729833462074169, 0.0049446546593871314},
    {200000, 0.0050000000000000001, 9.0493672872738528e-05},
    {200000, 0.0070710678118654753, 4.1020994082883898e-09},
    {200000, 3.4999999999999999e-06, 1},
    {200000, 0.59999999999999998, 0},
    {200000, 0.99999749999999998, 0},
};

TEST(Ks, KolmogorovSfMatchesScipyRecorded) {
  for (const KsReference& r : kKsReferences) {
    EXPECT_NEAR(KolmogorovSf(r.n, r.d), r.sf, kKsTol) << "n " << r.n << " d " << r.d;
    // scipy switches the cdf and the sf at different n d^2 for n > 140 (Pelz-Good vs
    // Smirnov), so 1 - sf and the cdf agree only to the Pelz-Good accuracy there.
    EXPECT_NEAR(KolmogorovCdf(r.n, r.d), 1.0 - r.sf, r.n > 140 ? 1e-6 : kKsTol)
        << "n " << r.n << " d " << r.d;
  }
}

TEST(Ks, DurbinMatrixAgreesWithClosedFormsAndSmirnov) {
  // n d <= 1: P(D_n <= d) = n!/n^n (2 n d - 1)^n (Ruben-Gambino).
  const double d = 0.8 / 10;
  double closed = 1.0;
  for (int i = 1; i <= 10; ++i) closed *= i / 10.0 * (2 * 10 * d - 1);
  EXPECT_NEAR(KolmogorovCdfDurbinMtw(10, d), closed, 1e-14);
  // Large d: 1 - cdf = 2 P(D+ >= d) up to a negligible overlap.
  EXPECT_NEAR(1.0 - KolmogorovCdfDurbinMtw(60, 0.3), 2 * SmirnovSf(60, 0.3), 1e-12);
}

TEST(Ks, TestOfRecordedSetsMatchesScipy) {
  for (const Reference& r : kReferences) {
    const std::vector<double> z = LoadValues(r.name);
    const GevParams p{r.ks_mu, r.ks_sigma, r.ks_xi};
    const KsResult ks = KsTest(z, [&](double v) { return GevCdf(p, v); });
    EXPECT_NEAR(ks.statistic, r.ks_d, 1e-12) << r.name;
    EXPECT_NEAR(ks.pvalue, r.ks_p, kKsTol) << r.name;
  }
}

TEST(Ks, TestAgainstOurFitMatchesScipyLive) {
  if (!ScipyAvailable()) GTEST_SKIP() << "/usr/bin/python3 has no scipy";
  for (const Reference& r : kReferences) {
    const std::vector<double> z = LoadValues(r.name);
    const GevFitSummary fit = FitGev(z);
    const GevParams p = fit.params;
    const KsResult ks = KsTest(z, [&](double v) { return GevCdf(p, v); });
    char args[512];
    std::snprintf(args, sizeof args, "ks %s/%s.txt %.17g %.17g %.17g", kDataDir.c_str(), r.name,
                  p.mu, p.sigma, p.xi);
    std::string text;
    ASSERT_TRUE(RunScipy(args, &text));
    std::istringstream in(text);
    double d, pv;
    in >> d >> pv;
    EXPECT_NEAR(ks.statistic, d, 1e-10) << r.name;
    EXPECT_NEAR(ks.pvalue, pv, kKsTol) << r.name;
  }
  // A spread of (n, d) pairs beyond the recorded grid.
  Rng rng(5);
  for (int i = 0; i < 20; ++i) {
    const std::size_t n = 2 + rng.UniformIndex(3000);
    const double d = std::sqrt(rng.Uniform(0.05, 6.0) / n);
    if (d >= 1.0) continue;
    std::string text;
    ASSERT_TRUE(RunScipy("kstwo " + std::to_string(n) + " " + std::to_string(d), &text));
    const double d_used = std::stod(std::to_string(d));
    EXPECT_NEAR(KolmogorovSf(n, d_used), std::stod(text), kKsTol) << n << " " << d_used;
  }
}

TEST(Gof, BootstrapGateIsSeededAndRejectsAWrongModel) {
  const std::vector<double> z = LoadValues("triangular_max50_m100");
  const GevFitSummary fit = FitGev(z);
  GofOptions o;
  o.num_bootstrap = 49;
  const GofSummary a = GevGoodnessOfFit(z, fit, o), b = GevGoodnessOfFit(z, fit, o);
  EXPECT_EQ(a.gating_pvalue, b.gating_pvalue);
  EXPECT_GE(a.gating_pvalue, 0.05);
  // Bimodal data are not GEV maxima: the gate rejects.
  std::vector<double> bimodal;
  Rng rng(9);
  for (int i = 0; i < 200; ++i) bimodal.push_back((i % 2 ? 10.0 : 0.0) + rng.Uniform01());
  const GofSummary c = GevGoodnessOfFit(bimodal, FitGev(bimodal), o);
  EXPECT_LT(c.gating_pvalue, 0.05);
}

// ---- bounds ------------------------------------------------------------------------------------

TEST(Bound, NeverBelowTheSampleMaximumAndNoneForHeavyTails) {
  for (const Reference& r : kReferences) {
    const std::vector<double> z = LoadValues(r.name);
    const double zmax = *std::max_element(z.begin(), z.end());
    for (const BoundMethod m : {BoundMethod::kOrderStatistic, BoundMethod::kDeltaMethod}) {
      BoundOptions o;
      o.method = m;
      const BoundSummary b = UpperBoundOfMaximum(z, o);
      if (b.status == BoundStatus::kBounded) {
        EXPECT_GE(b.upper_bound, zmax) << r.name;
        EXPECT_TRUE(std::isfinite(b.upper_bound));
      } else {
        EXPECT_TRUE(std::isinf(b.upper_bound));
        EXPECT_FALSE(b.reason.empty());
      }
      if (std::string(r.name).rfind("lognormal", 0) == 0) {
        EXPECT_EQ(b.status, BoundStatus::kUnbounded) << "xi > 0 must give no bound";
      }
    }
  }
}

TEST(Bound, LowerBoundOfMinimumIsTheNegatedUpperBound) {
  std::vector<double> z = LoadValues("triangular_max50_m100"), neg;
  for (double v : z) neg.push_back(-v);
  BoundOptions o;
  const BoundSummary up = UpperBoundOfMaximum(z, o);
  const BoundSummary lo = LowerBoundOfMinimum(neg, o);
  ASSERT_EQ(up.status, BoundStatus::kBounded);
  EXPECT_DOUBLE_EQ(lo.upper_bound, -up.upper_bound);
  EXPECT_LE(lo.upper_bound, *std::min_element(neg.begin(), neg.end()));
}

TEST(Bound, RejectsBadOptionsNamingTheValue) {
  const std::vector<double> z = LoadValues("triangular_max50_m100");
  BoundOptions o;
  o.confidence = 1.5;
  try {
    UpperBoundOfMaximum(z, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1.5"), std::string::npos);
  }
  EXPECT_THROW(UpperBoundOfMaximum(std::vector<double>(5, 1.0), BoundOptions{}), InputError);
}

// ---- confidence composition --------------------------------------------------------------------

TEST(Confidence, ProductBonferroniAndInverse) {
  EXPECT_NEAR(JointConfidence({0.99, 0.99, 0.99, 0.99, 0.99}, Composition::kIndependent),
              std::pow(0.99, 5), 1e-15);
  EXPECT_NEAR(JointConfidence({0.99, 0.98}, Composition::kBonferroni), 0.97, 1e-15);
  EXPECT_EQ(JointConfidence({0.5, 0.4}, Composition::kBonferroni), 0.0);
  for (const Composition c : {Composition::kIndependent, Composition::kBonferroni}) {
    const double each = PerBoundConfidence(0.95, 5, c);
    EXPECT_NEAR(JointConfidence(std::vector<double>(5, each), c), 0.95, 1e-14);
  }
  EXPECT_THROW(JointConfidence({1.2}, Composition::kIndependent), InputError);
  EXPECT_THROW(PerBoundConfidence(0.9, 0, Composition::kBonferroni), InputError);
}

// ---- calibration subset ------------------------------------------------------------------------

// Fast fixed-seed subset of bench/bench_evt_calibration: the shipped bound must cover at psi
// within binomial error (fail when misses exceed the 0.001 upper binomial quantile).
struct CalibrationPlan {
  const char* dist;
  int ns, nb;
};
std::ostream& operator<<(std::ostream& o, const CalibrationPlan& p) {
  return o << p.dist << " " << p.ns << "x" << p.nb;
}

class ShippedBoundCalibration : public ::testing::TestWithParam<CalibrationPlan> {};

TEST_P(ShippedBoundCalibration, CoversOnBoundedData) {
  const CalibrationPlan& plan = GetParam();
  const int reps = 300;
  const auto cells = RunCalibration(plan.dist, plan.ns, plan.nb, reps, {0.95, 0.99},
                                    {BoundMethod::kOrderStatistic}, 424242, 2);
  for (const CalibrationCell& c : cells) {
    const int misses = c.repetitions - c.covered;
    EXPECT_LE(misses, MaxAllowedMisses(reps, c.confidence, 0.001))
        << plan.dist << " " << plan.ns << "x" << plan.nb << " psi " << c.confidence;
    EXPECT_LT(c.unbounded, reps / 2) << "a bound that is mostly infinite is no bound";
    EXPECT_TRUE(std::isfinite(c.median_excess));
  }
}

INSTANTIATE_TEST_SUITE_P(Calibration, ShippedBoundCalibration,
                         ::testing::Values(CalibrationPlan{"uniform", 100, 100},
                                           CalibrationPlan{"triangular", 50, 50},
                                           CalibrationPlan{"truncnorm", 100, 10},
                                           CalibrationPlan{"paper", 100, 50}),
                         [](const ::testing::TestParamInfo<CalibrationPlan>& i) {
                           return std::string(i.param.dist) + std::to_string(i.param.ns) + "x" +
                                  std::to_string(i.param.nb);
                         });

// The same check has teeth: the delta-method bound (Wald end point) fails it on uniform
// maxima (its measured coverage there is about 0.83 at psi = 0.95; docs/evt.md, "Calibration").
TEST(Calibration, DeltaMethodFailsTheSameCheck) {
  const int reps = 300;
  const auto cells =
      RunCalibration("uniform", 200, 100, reps, {0.95}, {BoundMethod::kDeltaMethod}, 424242, 2);
  ASSERT_EQ(cells.size(), 1u);
  EXPECT_GT(cells[0].repetitions - cells[0].covered, MaxAllowedMisses(reps, 0.95, 0.001));
}

TEST(Calibration, MaxAllowedMissesIsABinomialQuantile) {
  // Binomial(300, 0.01): mean 3; P(X > 10) ~ 3e-4 <= 0.001 < P(X > 9).
  const int t = MaxAllowedMisses(300, 0.99, 0.001);
  EXPECT_GE(t, 8);
  EXPECT_LE(t, 11);
}

TEST(Calibration, ClopperPearsonMatchesClosedFormsAndTables) {
  // k = 0 and k = n have closed forms: (1 - alpha/2)^(1/n) edges.
  EXPECT_NEAR(ClopperPearson(0, 10, 0.95).upper, 1 - std::pow(0.025, 0.1), 1e-12);
  EXPECT_EQ(ClopperPearson(0, 10, 0.95).lower, 0.0);
  EXPECT_NEAR(ClopperPearson(10, 10, 0.95).lower, std::pow(0.025, 0.1), 1e-12);
  EXPECT_EQ(ClopperPearson(10, 10, 0.95).upper, 1.0);
  // R: binom.test(5, 10)$conf.int = 0.187086 0.812914; binom.test(3, 100) = 0.006230 0.085176.
  EXPECT_NEAR(ClopperPearson(5, 10, 0.95).lower, 0.187086, 1e-6);
  EXPECT_NEAR(ClopperPearson(5, 10, 0.95).upper, 0.812914, 1e-6);
  EXPECT_NEAR(ClopperPearson(3, 100, 0.95).lower, 0.006230, 1e-6);
  EXPECT_NEAR(ClopperPearson(3, 100, 0.95).upper, 0.085176, 1e-6);
  EXPECT_THROW(ClopperPearson(11, 10, 0.95), InputError);
  EXPECT_THROW(ClopperPearson(0, 0, 0.95), InputError);
  EXPECT_THROW(ClopperPearson(1, 10, 1.0), InputError);
}

}  // namespace
}  // namespace safed::evt

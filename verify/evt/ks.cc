#include "verify/evt/ks.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/error.h"

namespace safed::evt {
namespace {

double Clip(double p) { return std::min(1.0, std::max(0.0, p)); }

// log(n!/n^n) by Stirling's series (as scipy's _log_nfactorial_div_n_pow_n).
double LogNFactorialDivNPowN(double n) {
  static const double kC[] = {-2.955065359477124183e-2,  6.4102564102564102564e-3,
                              -1.9175269175269175269e-3, 8.4175084175084175084e-4,
                              -5.952380952380952381e-4,  7.9365079365079365079e-4,
                              -2.7777777777777777778e-3, 8.3333333333333333333e-2};
  const double rn = 1.0 / n, x = rn / n;
  double poly = 0.0;
  for (double c : kC) poly = poly * x + c;
  return std::log(n) / 2 - n + std::log(2 * M_PI) / 2 + rn * poly;
}

// Pelz and Good (1976) asymptotic series for P(D_n <= x) (scipy's _kolmogn_PelzGood).
double PelzGoodCdf(double n, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double pi2 = M_PI * M_PI, pi4 = pi2 * pi2, pi6 = pi4 * pi2;
  const double sqrt2pi = std::sqrt(2 * M_PI);
  const double z = std::sqrt(n) * x;
  const double z2 = z * z, z3 = z2 * z, z4 = z2 * z2, z6 = z4 * z2;
  const double qlog = -pi2 / 8 / z2;
  if (qlog < -708) return 0.0;
  double q = std::exp(qlog);
  const double k1a = -z2, k1b = pi2 / 4;
  const double k2a = 6 * z6 + 2 * z4, k2b = (2 * z4 - 5 * z2) * pi2 / 4,
               k2c = pi4 * (1 - 2 * z2) / 16;
  const double k3d = pi6 * (5 - 30 * z2) / 64, k3c = pi4 * (-60 * z2 + 212 * z4) / 16,
               k3b = pi2 * (135 * z4 - 96 * z6) / 4, k3a = -30 * z6 - 90 * z4 * z4;
  double K[4] = {0, 0, 0, 0};
  const int maxk = static_cast<int>(std::ceil(16 * z / M_PI));
  for (int k = maxk; k >= 1; --k) {
    const double mm = 2.0 * k - 1, m2 = mm * mm, m4 = m2 * m2, m6 = m4 * m2;
    const double qpower = std::pow(q, 8.0 * k);
    const double c[4] = {1.0, k1a + k1b * m2, k2a + k2b * m2 + k2c * m4,
                         k3a + k3b * m2 + k3c * m4 + k3d * m6};
    for (int i = 0; i < 4; ++i) K[i] = K[i] * qpower + c[i];
  }
  const double div[4] = {z, 6 * z4, 72 * z4 * z3, 6480 * z6 * z4};
  for (int i = 0; i < 4; ++i) K[i] = K[i] * q * sqrt2pi / div[i];
  q = std::exp(-pi2 / 2 / z2);
  double k2extra = 0.0, k3extra = 0.0;
  const double sqrt3z = std::sqrt(3.0) * z;
  for (int k = maxk; k >= 1; --k) {
    const double k2 = static_cast<double>(k) * k;
    const double qp = std::pow(q, k2);
    const double kspi = M_PI * k;
    k2extra += k2 * qp;
    k3extra += (sqrt3z + kspi) * (sqrt3z - kspi) * k2 * qp;
  }
  K[2] += k2extra * pi2 * sqrt2pi / (-36 * z3);
  K[3] += k3extra * pi2 * sqrt2pi / (216 * z6);
  double sum = 0.0;
  for (int i = 0; i < 4; ++i) sum += K[i] / std::pow(n, i / 2.0);
  return sum;
}

}  // namespace

double SmirnovSf(std::size_t n_int, double d) {
  if (!(d > 0.0)) return 1.0;
  if (d >= 1.0) return 0.0;
  const double n = static_cast<double>(n_int);
  // P(D+ >= d) = d sum_{j=0}^{floor(n(1-d))} C(n,j) (1-d-j/n)^(n-j) (d+j/n)^(j-1).
  const std::size_t jmax = static_cast<std::size_t>(std::floor(n * (1.0 - d)));
  const double lgn1 = std::lgamma(n + 1.0);
  double sum = 0.0;
  for (std::size_t j = 0; j <= jmax; ++j) {
    const double jd = static_cast<double>(j);
    const double a = 1.0 - d - jd / n;
    if (a <= 0.0) {
      if (j == n_int) sum += std::exp((jd - 1.0) * std::log(d + jd / n));  // 0^0 = 1
      continue;
    }
    const double logterm = lgn1 - std::lgamma(jd + 1.0) - std::lgamma(n - jd + 1.0) +
                           (n - jd) * std::log(a) + (jd - 1.0) * std::log(d + jd / n);
    sum += std::exp(logterm);
  }
  return Clip(d * sum);
}

double KolmogorovCdfDurbinMtw(std::size_t n_int, double d) {
  if (d >= 1.0) return 1.0;
  const double n = static_cast<double>(n_int);
  const double nd = n * d;
  if (nd <= 0.5) return 0.0;
  const int k = static_cast<int>(std::ceil(nd));
  const double h = k - nd;
  const int m = 2 * k - 1;
  std::vector<double> H(static_cast<std::size_t>(m) * m, 0.0), v(m), w(m);
  auto at = [m](std::vector<double>& M, int i, int j) -> double& {
    return M[static_cast<std::size_t>(i) * m + j];
  };
  double fac = 1.0;
  for (int j = 1; j <= m; ++j) {
    w[j - 1] = fac;
    fac /= j;
    v[j - 1] = (1.0 - std::pow(h, j)) * fac;
  }
  const double tt = std::pow(std::max(2 * h - 1.0, 0.0), m) - 2 * std::pow(h, m);
  v[m - 1] = (1.0 + tt) * fac;
  for (int i = 1; i < m; ++i)
    for (int r = i - 1; r < m; ++r) at(H, r, i) = w[r - (i - 1)];
  for (int r = 0; r < m; ++r) at(H, r, 0) = v[r];
  for (int c = 0; c < m; ++c) at(H, m - 1, c) = v[m - 1 - c];

  auto matmul = [m](const std::vector<double>& A, const std::vector<double>& B) {
    std::vector<double> C(static_cast<std::size_t>(m) * m, 0.0);
    for (int i = 0; i < m; ++i)
      for (int l = 0; l < m; ++l) {
        const double a = A[static_cast<std::size_t>(i) * m + l];
        if (a == 0.0) continue;
        const double* brow = &B[static_cast<std::size_t>(l) * m];
        double* crow = &C[static_cast<std::size_t>(i) * m];
        for (int j = 0; j < m; ++j) crow[j] += a * brow[j];
      }
    return C;
  };
  std::vector<double> P(static_cast<std::size_t>(m) * m, 0.0);
  for (int i = 0; i < m; ++i) at(P, i, i) = 1.0;
  const double ep128 = std::ldexp(1.0, 128);
  long expnt = 0, hexpnt = 0;
  std::size_t nn = n_int;
  while (nn > 0) {
    if (nn % 2) {
      P = matmul(P, H);
      expnt += hexpnt;
    }
    H = matmul(H, H);
    hexpnt *= 2;
    if (std::fabs(at(H, k - 1, k - 1)) > ep128) {
      for (double& x : H) x /= ep128;
      hexpnt += 128;
    }
    nn /= 2;
  }
  long double p = at(P, k - 1, k - 1);
  const long double epl = std::ldexp(1.0L, 128), eml = std::ldexp(1.0L, -128);
  for (std::size_t i = 1; i <= n_int; ++i) {
    p = static_cast<long double>(i) * p / n;
    if (std::fabs(p) < eml) {
      p *= epl;
      expnt -= 128;
    }
  }
  if (expnt != 0) p = std::ldexp(p, static_cast<int>(expnt));
  return Clip(static_cast<double>(p));
}

namespace {

// Simard-L'Ecuyer switching (see header); returns {cdf, sf}.
void Kolmogorov(std::size_t n_int, double x, bool want_cdf, double* out) {
  const double n = static_cast<double>(n_int);
  auto both = [&](double cdfprob, double sfprob) { *out = Clip(want_cdf ? cdfprob : sfprob); };
  if (x >= 1.0) return both(1.0, 0.0);
  if (x <= 0.0) return both(0.0, 1.0);
  const double t = n * x;
  if (t <= 1.0) {
    if (t <= 0.5) return both(0.0, 1.0);
    double prob;
    if (n_int <= 140) {
      prob = 1.0;
      for (std::size_t i = 1; i <= n_int; ++i)
        prob *= static_cast<double>(i) * (1.0 / n) * (2 * t - 1);
    } else {
      prob = std::exp(LogNFactorialDivNPowN(n) + n * std::log(2 * t - 1));
    }
    return both(prob, 1.0 - prob);
  }
  if (t >= n - 1) {
    const double prob = 2 * std::pow(1.0 - x, n);
    return both(1 - prob, prob);
  }
  if (x >= 0.5) {
    const double prob = 2 * SmirnovSf(n_int, x);
    return both(1.0 - prob, prob);
  }
  const double nxsquared = t * x;
  if (n_int <= 140) {
    if (nxsquared <= 4) {
      const double prob = KolmogorovCdfDurbinMtw(n_int, x);
      return both(prob, 1.0 - prob);
    }
    const double prob = 2 * SmirnovSf(n_int, x);
    return both(1.0 - prob, prob);
  }
  if (!want_cdf) {
    if (nxsquared >= 370.0) return both(1.0, 0.0);
    if (nxsquared >= 2.2) {
      const double prob = 2 * SmirnovSf(n_int, x);
      return both(1.0 - prob, prob);
    }
  }
  double cdfprob;
  if (nxsquared >= 18.0) {
    cdfprob = 1.0;
  } else if (n_int <= 100000 && n * std::pow(x, 1.5) <= 1.4) {
    cdfprob = KolmogorovCdfDurbinMtw(n_int, x);
  } else {
    cdfprob = PelzGoodCdf(n, x);
  }
  return both(cdfprob, 1.0 - cdfprob);
}

}  // namespace

double KolmogorovCdf(std::size_t n, double d) {
  double p;
  Kolmogorov(n, d, true, &p);
  return p;
}

double KolmogorovSf(std::size_t n, double d) {
  double p;
  Kolmogorov(n, d, false, &p);
  return p;
}

KsResult KsTest(std::vector<double> data, const std::function<double(double)>& cdf) {
  if (data.empty()) throw InputError("KS test of an empty sample", "KsTest");
  std::sort(data.begin(), data.end());
  const double n = static_cast<double>(data.size());
  double d = 0.0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double f = cdf(data[i]);
    d = std::max({d, (static_cast<double>(i) + 1.0) / n - f, f - static_cast<double>(i) / n});
  }
  KsResult r;
  r.statistic = d;
  r.pvalue = KolmogorovSf(data.size(), d);
  return r;
}

}  // namespace safed::evt

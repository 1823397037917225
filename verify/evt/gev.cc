#include "verify/evt/gev.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "common/error.h"

namespace safed::evt {
namespace {

constexpr double kSeriesBelow = 0.05;  // |u| below this: Taylor series (Gumbel branch)
constexpr int kSeriesTerms = 18;       // 0.05^17 < 1e-22

// g(u) = log1p(u)/u and its first two derivatives, for u > -1.
struct G {
  double g, g1, g2;
};

G EvalG(double u) {
  G r{0.0, 0.0, 0.0};
  if (std::fabs(u) < kSeriesBelow) {
    // g = sum (-1)^k u^k/(k+1); g' = sum (-1)^k k u^(k-1)/(k+1);
    // g'' = sum (-1)^k k(k-1) u^(k-2)/(k+1). Horner from the highest term.
    for (int k = kSeriesTerms; k >= 0; --k) {
      const double sign = (k % 2) ? -1.0 : 1.0;
      r.g = r.g * u + sign / (k + 1);
      if (k >= 1) r.g1 = r.g1 * u + sign * k / (k + 1);
      if (k >= 2) r.g2 = r.g2 * u + sign * k * (k - 1) / (k + 1);
    }
    return r;
  }
  const double L = std::log1p(u);
  const double a = 1.0 / (1.0 + u);
  r.g = L / u;
  r.g1 = (u * a - L) / (u * u);
  r.g2 = (2.0 * L - 2.0 * u * a - u * u * a * a) / (u * u * u);
  return r;
}

}  // namespace

double GevParams::UpperEndpoint() const {
  return xi < 0.0 ? mu - sigma / xi : std::numeric_limits<double>::infinity();
}

double GevCdf(const GevParams& p, double z) {
  const double y = (z - p.mu) / p.sigma;
  const double u = p.xi * y;
  if (1.0 + u <= 0.0) return p.xi > 0.0 ? 0.0 : 1.0;
  const double s = y * EvalG(u).g;
  return std::exp(-std::exp(-s));
}

double GevLogPdf(const GevParams& p, double z) {
  const double y = (z - p.mu) / p.sigma;
  const double u = p.xi * y;
  if (1.0 + u <= 0.0) return -std::numeric_limits<double>::infinity();
  const double s = y * EvalG(u).g;
  return -std::log(p.sigma) - (1.0 + p.xi) * s - std::exp(-s);
}

double GevQuantile(const GevParams& p, double prob) {
  if (!(prob > 0.0 && prob < 1.0)) {
    if (prob == 0.0) return p.xi > 0.0 ? p.mu - p.sigma / p.xi : -HUGE_VAL;
    if (prob == 1.0) return p.UpperEndpoint();
    return std::numeric_limits<double>::quiet_NaN();
  }
  const double s = -std::log(-std::log(prob));
  const double w = p.xi * s;
  const double y = std::fabs(w) < 1e-12 ? s * (1.0 + 0.5 * w) : std::expm1(w) / p.xi;
  return p.mu + p.sigma * y;
}

bool GevNegLogLik(const std::vector<double>& z, const GevParams& p, double* nll, Vec3* grad,
                  Mat3* hess) {
  if (!(p.sigma > 0.0) || !std::isfinite(p.mu) || !std::isfinite(p.xi)) return false;
  const double sigma = p.sigma, xi = p.xi, inv_sigma = 1.0 / sigma;
  const double inv_xi = xi != 0.0 ? 1.0 / xi : 0.0;
  const double log_sigma = std::log(sigma);
  double f = 0.0;
  double g0 = 0.0, g1 = 0.0, g2 = 0.0;                                      // gradient sums
  double h00 = 0.0, h01 = 0.0, h02 = 0.0, h11 = 0.0, h12 = 0.0, h22 = 0.0;  // Hessian sums
  const bool want_grad = grad != nullptr || hess != nullptr;
  const bool want_hess = hess != nullptr;
  for (const double zi : z) {
    const double y = (zi - p.mu) * inv_sigma;
    const double u = xi * y;
    if (!(1.0 + u > 0.0)) return false;
    // s = y g(u); s_xi = y^2 g'(u); s_xixi = y^3 g''(u). Closed forms away from u = 0 are
    // written with 1/xi powers to avoid divisions by u.
    double s, sx = 0.0, sxx = 0.0;
    double a = 0.0;
    if (want_grad) a = 1.0 / (1.0 + u);
    if (std::fabs(u) < kSeriesBelow) {
      if (want_grad) {
        const G gg = EvalG(u);
        s = y * gg.g;
        sx = y * y * gg.g1;
        sxx = y * y * y * gg.g2;
      } else {
        s = y * EvalG(u).g;
      }
    } else {
      // For 1 + u in [1/4, 3/4] or above 5/4, log(1 + u) is as accurate as log1p(u): the sum
      // is rounded by at most half an ulp of 1 (relative 2.2e-16 of the sum) and the logarithm
      // is at least 0.22 in magnitude; glibc's log is faster than its log1p.
      const bool plain_log = u >= 0.25 || (u <= -0.25 && u >= -0.75);
      const double L = plain_log ? std::log(1.0 + u) : std::log1p(u);
      s = L * inv_xi;
      if (want_grad) {
        const double ua = u * a;
        sx = (ua - L) * inv_xi * inv_xi;
        if (want_hess) sxx = (2.0 * L - 2.0 * ua - ua * ua) * inv_xi * inv_xi * inv_xi;
      }
    }
    const double es = std::exp(-s);
    f += (1.0 + xi) * s + es;
    if (!want_grad) continue;
    const double q = (1.0 + xi) - es;  // d nll_i / d s
    // First derivatives of s in (mu, sigma, xi).
    const double s0 = -a * inv_sigma;
    const double s1 = s0 * y;
    const double s2 = sx;
    g0 += q * s0;
    g1 += q * s1;
    g2 += s + q * s2;
    if (!want_hess) continue;
    const double inv_s2 = inv_sigma * inv_sigma;
    const double aa = a * a;
    const double s00 = -xi * aa * inv_s2;
    const double s01 = (-xi * aa * y + a) * inv_s2;
    const double s11 = (-xi * aa * y * y + 2.0 * a * y) * inv_s2;
    const double s02 = y * aa * inv_sigma;
    const double s12 = y * s02;
    const double s22 = sxx;
    h00 += es * s0 * s0 + q * s00;
    h01 += es * s0 * s1 + q * s01;
    h11 += es * s1 * s1 + q * s11;
    h02 += s0 + es * s0 * s2 + q * s02;
    h12 += s1 + es * s1 * s2 + q * s12;
    h22 += 2.0 * s2 + es * s2 * s2 + q * s22;
  }
  const double m = static_cast<double>(z.size());
  if (nll != nullptr) *nll = f + m * log_sigma;
  if (grad != nullptr) *grad = {g0, g1 + m * inv_sigma, g2};
  if (hess != nullptr) {
    h11 -= m * inv_sigma * inv_sigma;
    *hess = {{{h00, h01, h02}, {h01, h11, h12}, {h02, h12, h22}}};
  }
  return std::isfinite(f);
}

BatchMaxima ComputeBatchMaxima(const std::vector<double>& values, std::size_t block_size) {
  if (block_size == 0) throw InputError("block size must be positive, got 0", "block size");
  if (values.size() < block_size) {
    throw InputError("fewer values (" + std::to_string(values.size()) + ") than one block of " +
                         std::to_string(block_size),
                     "block size");
  }
  BatchMaxima out;
  const std::size_t num_blocks = values.size() / block_size;
  out.maxima.reserve(num_blocks);
  for (std::size_t b = 0; b < num_blocks; ++b) {
    double m = values[b * block_size];
    for (std::size_t i = 1; i < block_size; ++i) m = std::max(m, values[b * block_size + i]);
    out.maxima.push_back(m);
  }
  out.num_dropped = values.size() - num_blocks * block_size;
  return out;
}

}  // namespace safed::evt

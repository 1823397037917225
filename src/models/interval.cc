#include "models/interval.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

constexpr const char* kWhere = "interval bound propagation";
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kUnitRoundoff = 0x1.0p-53;                   // u
constexpr double kTiny = std::numeric_limits<double>::min();  // DBL_MIN, the smallest normal
// Relative widening of a tanh or softplus value: covers a libm within 4 ulp (8 u) per call,
// so softplus = log1p(exp(z)) within 16 u, doubled because the bound is taken around the
// computed (not the exact) value at the interval's end, with room for the widening's rounding.
constexpr double kActivationRelative = 40 * kUnitRoundoff;
constexpr double kSoftplusThreshold = 20.0;  // PyTorch's default, as in models/mlp.cc

double Up(double v) { return std::nextafter(v, kInf); }
double Down(double v) { return std::nextafter(v, -kInf); }

// Bounds above / below both the exact and the libm value of a transcendental activation whose
// computed value at the interval's end is t (see kActivationRelative).
double WidenUp(double t) { return Up(Up(t + kActivationRelative * std::abs(t)) + kTiny); }
double WidenDown(double t) { return Down(Down(t - kActivationRelative * std::abs(t)) - kTiny); }

std::string Number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return FormatDouble(v);
}

// PyTorch's softplus is log1p(exp(z)) for z <= 20 and z above: nondecreasing on each piece,
// with a drop of 2.1e-9 at the threshold (log1p(exp(20)) > 20 + 2e-9). Over [lo, hi] it lies
// in [min(sp(lo), 20), max(sp(min(hi, 20)), hi)] (the 20 and hi terms only when hi > 20), and
// in [lo, hi] when lo > 20. The lower end is >= 0 (both the exact and the libm value are).
void SoftplusRange(double* lo, double* hi) {
  if (*lo > kSoftplusThreshold) return;  // identity piece
  double lower = WidenDown(Activate(Activation::kSoftplus, *lo));
  double upper = WidenUp(Activate(Activation::kSoftplus, std::min(*hi, kSoftplusThreshold)));
  if (*hi > kSoftplusThreshold) {
    lower = std::min(lower, kSoftplusThreshold);
    upper = std::max(upper, *hi);
  }
  *lo = std::max(lower, 0.0);
  *hi = upper;
}

// [lo, hi] <- a box containing act(z) (exact or as computed by Activate) for z in [lo, hi].
void ActivationRange(Activation a, double* lo, double* hi) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kReLU:  // exact in floating point
      *lo = std::max(*lo, 0.0);
      *hi = std::max(*hi, 0.0);
      return;
    case Activation::kTanh:
      *lo = WidenDown(std::tanh(*lo));
      *hi = WidenUp(std::tanh(*hi));
      return;
    case Activation::kSoftplus:
      SoftplusRange(lo, hi);
      return;
  }
}

// One layer (interval.h): [lo, hi] <- a box containing act(W a + b) for every a in [lo, hi],
// in exact arithmetic and as the forward pass computes it.
void PropagateLayer(const DenseLayer& l, std::size_t layer, Eigen::VectorXd* lo,
                    Eigen::VectorXd* hi) {
  const Eigen::Index fan_in = l.weight.cols();
  const Eigen::VectorXd c = 0.5 * *lo + 0.5 * *hi;
  Eigen::VectorXd r(fan_in);  // rounded up: [c - r, c + r] contains [lo, hi]
  for (Eigen::Index j = 0; j < fan_in; ++j) r[j] = Up(std::max((*hi)[j] - c[j], c[j] - (*lo)[j]));
  const Eigen::MatrixXd abs_w = l.weight.cwiseAbs();
  const Eigen::VectorXd centre = l.weight * c + l.bias;
  const Eigen::VectorXd radius = abs_w * r;
  const Eigen::VectorXd scale = abs_w * (c.cwiseAbs() + r) + l.bias.cwiseAbs();
  // 4 gamma_k, k = fan-in + 2, rounded up (k u is exact; 1 - k u is rounded down).
  const double k = static_cast<double>(fan_in + 2);
  const double gamma4 = 4 * Up((k * kUnitRoundoff) / Down(1.0 - k * kUnitRoundoff));
  const double absolute = 4 * k * kTiny;  // underflowed products
  const Eigen::Index out = l.weight.rows();
  lo->resize(out);
  hi->resize(out);
  for (Eigen::Index i = 0; i < out; ++i) {
    const double e = Up(Up(gamma4 * scale[i]) + absolute);
    double zl = Down(Down(centre[i] - radius[i]) - e);
    double zh = Up(Up(centre[i] + radius[i]) + e);
    if (std::isnan(zl) || std::isnan(zh)) {  // overflow: let the activation decide
      zl = -kInf;
      zh = kInf;
    }
    ActivationRange(l.activation, &zl, &zh);
    if (!std::isfinite(zl) || !std::isfinite(zh)) {
      throw InputError("the box is too large: the bound of layer " + std::to_string(layer) +
                           ", unit " + std::to_string(i) + " overflows ([" + Number(zl) + ", " +
                           Number(zh) + "])",
                       kWhere);
    }
    (*lo)[i] = zl;
    (*hi)[i] = zh;
  }
}

}  // namespace

void CheckIntervalBox(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, Eigen::Index size,
                      const std::string& where) {
  if (lower.size() != size || upper.size() != size) {
    throw InputError("box has " + std::to_string(lower.size()) + " lower and " +
                         std::to_string(upper.size()) + " upper bounds, expected " +
                         std::to_string(size),
                     where);
  }
  for (Eigen::Index i = 0; i < size; ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    if (!std::isfinite(lower[i])) {
      throw InputError("lower" + at + " = " + Number(lower[i]) + " is not finite", where);
    }
    if (!std::isfinite(upper[i])) {
      throw InputError("upper" + at + " = " + Number(upper[i]) + " is not finite", where);
    }
    if (lower[i] > upper[i]) {
      throw InputError(
          "lower" + at + " = " + Number(lower[i]) + " > upper" + at + " = " + Number(upper[i]),
          where);
    }
  }
}

IntervalBox PropagateInterval(const Mlp& mlp, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper) {
  CheckIntervalBox(lower, upper, mlp.input_dim(), kWhere);
  IntervalBox box{lower, upper};
  for (std::size_t k = 0; k < mlp.layers().size(); ++k) {
    PropagateLayer(mlp.layers()[k], k, &box.lower, &box.upper);
  }
  return box;
}

}  // namespace safed

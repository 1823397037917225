// Sound interval bound propagation (IBP) through an Mlp (models/mlp.h): for an input box
// [lower, upper], an output box that contains net(x) for every x in the input box, used to
// bound a learned function over a region (e.g. the disturbance bound w over a tracking tube's
// box, the planner's remark after Jordan & Dimakis 2020).
//
// What it computes, layer by layer, from the box [l, u] of the layer's input:
//   c = (l + u) / 2, r >= max(u - c, c - l)            (rounded up: [c - r, c + r] covers [l, u])
//   c' = W c + b,  r' = |W| r                          (the exact range of W a + b over the box)
//   [c' - r' - e, c' + r' + e],  e = 4 gamma_k S + 4 k DBL_MIN,  S = |W| (|c| + r) + |b|,
//   gamma_k = k u / (1 - k u), u = 2^-53, k = fan-in + 2,
// then the activation at both ends, widened outward for the activation's own rounding.
//
// Why it is sound (for both the exact-arithmetic network and the floating-point Forward /
// ForwardBatch, which run the same formulas in a different summation order):
//   - the dot products: a dot product of length n computed in any order (with or without FMA)
//     is within gamma_n |W| |a| of the exact one (Higham, Accuracy and Stability of Numerical
//     Algorithms, 2nd ed., eq. 3.5), plus n * 2^-1075 for underflowed products. e covers our
//     rounding of c' and r', the forward pass's rounding of W a + b at any a in the box, and
//     (the factor 4 against 2) the rounding of S and e themselves; every final addition is
//     rounded outward with std::nextafter.
//   - the activations are nondecreasing (identity, ReLU, tanh), so the image of [lo, hi] is
//     [act(lo), act(hi)]. PyTorch's thresholded softplus (z for z > 20, log1p(exp(z))
//     otherwise) is nondecreasing except for a drop of 2.1e-9 just above the threshold; its
//     bounds use the smooth softplus at the threshold (models/interval.cc SoftplusRange).
//     identity and ReLU are exact in floating point; tanh and softplus (libm calls, not
//     correctly rounded and not necessarily monotone to the last bit) are widened by 40 u
//     relative plus DBL_MIN absolute, which covers any libm within 4 ulp of the true value
//     per call (glibc: exp, log1p 1 ulp; tanh 2 ulp).
//   Assumes IEEE double arithmetic in round-to-nearest (the default; no -ffast-math).
//
// Tightness: for a single affine layer the result is the exact range [c' - r', c' + r'] up to
// that widening (relative ~ 4 (fan-in + 2) u of |W| (|c| + r) + |b|). Through several layers
// IBP ignores correlations between units, so the box can be much wider than the true range.
#pragma once

#include <Eigen/Core>
#include <string>

#include "models/mlp.h"

namespace safed {

struct IntervalBox {
  Eigen::VectorXd lower, upper;
};

// Throws InputError (at `where`) unless lower and upper both have `size` entries, are finite,
// and lower <= upper elementwise; the message names the offending index and value.
void CheckIntervalBox(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, Eigen::Index size,
                      const std::string& where);

// The output box of `mlp` over the input box [lower, upper] (see above): for every x with
// lower <= x <= upper, lower' <= mlp(x) <= upper' elementwise. Throws InputError for a box of
// the wrong size, a non-finite bound, lower > upper, or a box so large that a bound overflows.
IntervalBox PropagateInterval(const Mlp& mlp, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper);

}  // namespace safed

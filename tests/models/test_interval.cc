// Interval bound propagation (models/interval.h) and DisturbanceBound::UpperBoundOverBox:
// soundness against brute-force sampling and the box's vertices, tightness for one affine
// layer, degenerate boxes, the softplus threshold, input selection and bad inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "common/error.h"
#include "models/components.h"
#include "models/interval.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::JacobiansAgree;
using testing::NumericJacobian;
using testing::RandomMlp;
using testing::RandomVector;

constexpr int kSamples = 20000;
constexpr double kU = 0x1.0p-53;

const Activation kAll[] = {Activation::kIdentity, Activation::kReLU, Activation::kTanh,
                           Activation::kSoftplus};

// A random box: centres in [-2, 2], half-widths in [0, 1].
IntervalBox RandomBox(int n, Rng& rng) {
  const Eigen::VectorXd c = RandomVector(n, -2, 2, rng), r = RandomVector(n, 0, 1, rng);
  return {c - r, c + r};
}

// kSamples uniform points of the box (columns), then its 2^n vertices when n <= 10.
Eigen::MatrixXd PointsOf(const IntervalBox& box, Rng& rng) {
  const Eigen::Index n = box.lower.size();
  const Eigen::Index vertices = n <= 10 ? (Eigen::Index{1} << n) : 0;
  Eigen::MatrixXd p(n, kSamples + vertices);
  for (Eigen::Index k = 0; k < kSamples; ++k) {
    for (Eigen::Index i = 0; i < n; ++i) p(i, k) = rng.Uniform(box.lower[i], box.upper[i]);
  }
  for (Eigen::Index v = 0; v < vertices; ++v) {
    for (Eigen::Index i = 0; i < n; ++i) {
      p(i, kSamples + v) = (v >> i) & 1 ? box.upper[i] : box.lower[i];
    }
  }
  return p;
}

// Every column of `values` lies in [bound.lower, bound.upper]; reports the worst violation.
::testing::AssertionResult Inside(const Eigen::MatrixXd& values, const IntervalBox& bound) {
  for (Eigen::Index k = 0; k < values.cols(); ++k) {
    for (Eigen::Index i = 0; i < values.rows(); ++i) {
      if (!(values(i, k) >= bound.lower[i] && values(i, k) <= bound.upper[i])) {
        return ::testing::AssertionFailure()
               << "point " << k << ", output " << i << ": " << values(i, k) << " outside ["
               << bound.lower[i] << ", " << bound.upper[i] << "]";
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// The message of the InputError that `f` throws ("" if none).
template <typename F>
std::string InputErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// ---------------------------------------------------------------- PropagateInterval
TEST(Interval, SampledOutputsNeverLeaveTheBounds) {
  Rng rng(11);
  for (Activation hidden : kAll) {
    for (Activation out : kAll) {
      for (const std::vector<int>& sizes :
           {std::vector<int>{3, 16, 12, 4}, std::vector<int>{6, 8, 8, 8, 3}}) {
        const std::vector<Activation> acts(sizes.size() - 2, hidden);
        std::vector<Activation> all = acts;
        all.push_back(out);
        const Mlp net = RandomMlp(sizes, all, rng);
        for (int b = 0; b < 3; ++b) {
          const IntervalBox box = RandomBox(sizes[0], rng);
          const IntervalBox bound = PropagateInterval(net, box.lower, box.upper);
          const Eigen::MatrixXd points = PointsOf(box, rng);
          EXPECT_TRUE(Inside(net.ForwardBatch(points), bound))
              << ActivationName(hidden) << " / " << ActivationName(out) << ", box " << b;
          Eigen::MatrixXd single(net.output_dim(), 1000);
          for (Eigen::Index k = 0; k < 1000; ++k) {
            single.col(k) = net.Forward(points.col(points.cols() - 1 - k));
          }
          EXPECT_TRUE(Inside(single, bound)) << ActivationName(hidden) << ", box " << b;
        }
      }
    }
  }
}

TEST(Interval, LargeWeightsCrossTheSoftplusThreshold) {
  // Pre-activations of order 30 around softplus's threshold 20, and saturated tanh.
  Rng rng(12);
  for (Activation hidden : {Activation::kSoftplus, Activation::kTanh}) {
    Mlp base = RandomMlp({4, 10, 10, 3}, {hidden, hidden, Activation::kSoftplus}, rng);
    std::vector<DenseLayer> layers = base.layers();
    for (DenseLayer& l : layers) {
      l.weight *= 30.0;
      l.bias = (l.bias.array() * 10.0 + 20.0).matrix();
    }
    const Mlp net(layers);
    for (int b = 0; b < 3; ++b) {
      const IntervalBox box = RandomBox(4, rng);
      const IntervalBox bound = PropagateInterval(net, box.lower, box.upper);
      EXPECT_TRUE(Inside(net.ForwardBatch(PointsOf(box, rng)), bound)) << b;
    }
  }
}

TEST(Interval, SoftplusDropAboveTheThresholdIsCovered) {
  // softplus(20) = log1p(exp(20)) = 20 + 2.06e-9 but softplus(20 + 1e-12) = 20 + 1e-12: the
  // function drops just above the threshold, so neither end alone bounds it.
  DenseLayer l;
  l.weight = Eigen::MatrixXd::Identity(1, 1);
  l.bias = Eigen::VectorXd::Zero(1);
  l.activation = Activation::kSoftplus;
  const Mlp net({l});
  const double at = Activate(Activation::kSoftplus, 20.0);
  const double above = std::nextafter(20.0, 30.0);
  ASSERT_GT(at, 20.0 + 2e-9);
  IntervalBox b = PropagateInterval(net, Eigen::VectorXd::Constant(1, 19.0),
                                    Eigen::VectorXd::Constant(1, 20.0 + 1e-12));
  EXPECT_GE(b.upper[0], at);
  EXPECT_LE(b.lower[0], Activate(Activation::kSoftplus, 19.0));
  b = PropagateInterval(net, Eigen::VectorXd::Constant(1, 20.0),
                        Eigen::VectorXd::Constant(1, 21.0));
  EXPECT_LE(b.lower[0], above);
  EXPECT_GE(b.upper[0], at);
  EXPECT_GE(b.upper[0], 21.0);
  // Entirely above the threshold: the identity piece, bounded to the rounding of one layer.
  b = PropagateInterval(net, Eigen::VectorXd::Constant(1, 25.0),
                        Eigen::VectorXd::Constant(1, 26.0));
  EXPECT_NEAR(b.lower[0], 25.0, 1e-13);
  EXPECT_NEAR(b.upper[0], 26.0, 1e-13);
}

TEST(Interval, OneAffineLayerGivesTheExactRange) {
  Rng rng(13);
  for (Activation a : {Activation::kIdentity, Activation::kReLU}) {
    for (int trial = 0; trial < 20; ++trial) {
      const Mlp net = RandomMlp({5, 7}, {a}, rng);
      const DenseLayer& l = net.layers()[0];
      const IntervalBox box = RandomBox(5, rng);
      const IntervalBox bound = PropagateInterval(net, box.lower, box.upper);
      for (Eigen::Index i = 0; i < 7; ++i) {
        long double lo = l.bias[i], hi = l.bias[i];
        for (Eigen::Index j = 0; j < 5; ++j) {
          const long double p = static_cast<long double>(l.weight(i, j)) * box.lower[j];
          const long double q = static_cast<long double>(l.weight(i, j)) * box.upper[j];
          lo += std::min(p, q);
          hi += std::max(p, q);
        }
        if (a == Activation::kReLU) {
          lo = std::max(lo, 0.0L);
          hi = std::max(hi, 0.0L);
        }
        const double scale =
            std::max({1.0, std::abs(static_cast<double>(lo)), std::abs(static_cast<double>(hi))});
        EXPECT_LE(bound.lower[i], static_cast<double>(lo));
        EXPECT_GE(bound.upper[i], static_cast<double>(hi));
        EXPECT_NEAR(bound.lower[i], static_cast<double>(lo), 1e-12 * scale) << trial << " " << i;
        EXPECT_NEAR(bound.upper[i], static_cast<double>(hi), 1e-12 * scale) << trial << " " << i;
      }
    }
  }
}

TEST(Interval, CancellationIsCoveredByTheRoundingBound) {
  // 1e16 + 1 - 1e16 is 1 exactly but 0 in floating point (left to right): the bound holds
  // both, which the interval's centre alone (the forward pass's value) would not.
  DenseLayer l;
  l.weight = Eigen::RowVector3d(1, 1, -1);
  l.bias = Eigen::VectorXd::Zero(1);
  for (Activation a : kAll) {
    l.activation = a;
    const Mlp net({l});
    const Eigen::Vector3d x(1e16, 1, 1e16);
    const IntervalBox b = PropagateInterval(net, x, x);
    EXPECT_TRUE(Inside(net.Forward(x), b)) << ActivationName(a);
    EXPECT_LE(b.lower[0], Activate(a, 0.0)) << ActivationName(a);
    EXPECT_GE(b.upper[0], Activate(a, 1.0)) << ActivationName(a);
    EXPECT_LE(b.upper[0] - b.lower[0], 100.0) << ActivationName(a);  // 2 e, e = 4 gamma_5 2e16
  }
}

TEST(Interval, DegenerateBoxBracketsForwardWithinRounding) {
  Rng rng(14);
  for (Activation a : kAll) {
    // One layer: the width is at most twice the documented widening, 2 (4 gamma_k S), plus the
    // input radius's rounding (the smallest subnormal) and the activation's.
    const Mlp one = RandomMlp({6, 5}, {a}, rng);
    const Mlp deep = RandomMlp({6, 32, 32, 32, 4}, {a, a, a, a}, rng);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::VectorXd x = RandomVector(6, -3, 3, rng);
      const IntervalBox b1 = PropagateInterval(one, x, x);
      const Eigen::MatrixXd xs = x;
      EXPECT_TRUE(Inside(one.Forward(x), b1));
      EXPECT_TRUE(Inside(one.ForwardBatch(xs), b1));
      const DenseLayer& l = one.layers()[0];
      const Eigen::VectorXd s = l.weight.cwiseAbs() * x.cwiseAbs() + l.bias.cwiseAbs();
      const Eigen::VectorXd y = one.Forward(x);
      for (Eigen::Index i = 0; i < 5; ++i) {
        const double allowed = 2 * 4.01 * 8 * kU * s[i] + 100 * kU * std::abs(y[i]) + 1e-300;
        EXPECT_LE(b1.upper[i] - b1.lower[i], allowed) << ActivationName(a) << " " << i;
      }
      // Several layers: each adds its widening (<= 4 gamma_k s_k, s_k the magnitudes of the
      // absolute network below, which also dominate the radius |W| r carried up), so the
      // width is <= 2 L (4 gamma_k + 40 u) s_L.
      const IntervalBox bd = PropagateInterval(deep, x, x);
      const Eigen::VectorXd yd = deep.Forward(x);
      EXPECT_TRUE(Inside(yd, bd));
      EXPECT_TRUE(Inside(deep.ForwardBatch(xs), bd));
      Eigen::VectorXd mag = x.cwiseAbs();
      for (const DenseLayer& dl : deep.layers()) {
        mag = (dl.weight.cwiseAbs() * mag + dl.bias.cwiseAbs()).array() + 1.0;  // softplus(0) < 1
      }
      const double layers = static_cast<double>(deep.layers().size());
      for (Eigen::Index i = 0; i < 4; ++i) {
        const double allowed = 2 * layers * (4.01 * 34 * kU + 40 * kU) * mag[i];
        EXPECT_LE(bd.upper[i] - bd.lower[i], allowed) << ActivationName(a) << " " << i;
        EXPECT_LE(bd.upper[i] - bd.lower[i], 1e-11 * (1 + std::abs(yd[i])));
      }
    }
  }
}

TEST(Interval, BadInputsThrowInputError) {
  Rng rng(15);
  const Mlp net = RandomMlp({3, 4, 2}, {Activation::kTanh, Activation::kReLU}, rng);
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(3, -1), hi = Eigen::VectorXd::Ones(3);
  auto propagate = [&](const Eigen::VectorXd& l, const Eigen::VectorXd& u) {
    return InputErrorOf([&] { PropagateInterval(net, l, u); });
  };
  EXPECT_EQ(propagate(lo, hi), "");
  EXPECT_NE(propagate(Eigen::VectorXd::Zero(2), hi).find("2 lower and 3 upper"), std::string::npos);
  EXPECT_NE(propagate(lo, Eigen::VectorXd::Zero(4)).find("expected 3"), std::string::npos);
  Eigen::VectorXd bad = lo;
  bad[1] = std::nan("");
  EXPECT_NE(propagate(bad, hi).find("lower[1] = nan is not finite"), std::string::npos);
  bad = hi;
  bad[2] = std::numeric_limits<double>::infinity();
  EXPECT_NE(propagate(lo, bad).find("upper[2] = inf is not finite"), std::string::npos);
  bad = lo;
  bad[0] = -std::numeric_limits<double>::infinity();
  EXPECT_NE(propagate(bad, hi).find("lower[0] = -inf"), std::string::npos);
  bad = lo;
  bad[2] = 1.5;
  EXPECT_NE(propagate(bad, hi).find("lower[2] = 1.5 > upper[2] = 1"), std::string::npos);
  // A finite box whose bounds overflow: refused, naming the layer.
  DenseLayer wide;
  wide.weight = Eigen::MatrixXd::Constant(4, 3, 2.0);
  wide.bias = Eigen::VectorXd::Zero(4);
  wide.activation = Activation::kReLU;
  const Mlp relu({wide});
  const Eigen::VectorXd huge = Eigen::VectorXd::Constant(3, 1e308);
  EXPECT_NE(InputErrorOf([&] {
              PropagateInterval(relu, -huge, huge);
            }).find("too large: the bound of layer 0, unit 0 overflows ([0, inf])"),
            std::string::npos);
  // tanh saturates: the same box through a tanh layer is fine.
  wide.activation = Activation::kTanh;
  const Mlp tanh({wide});
  const IntervalBox t = PropagateInterval(tanh, -huge, huge);
  EXPECT_LE(t.upper.maxCoeff(), 1 + 1e-14);
  EXPECT_GE(t.lower.minCoeff(), -1 - 1e-14);
}

// ---------------------------------------------------------------- UpperBoundOverBox
// The largest value of w over kSamples points of the box and its vertices, per output.
Eigen::VectorXd SampledMax(const NetworkDisturbanceBound& w, const IntervalBox& x,
                           const IntervalBox& u, Rng& rng) {
  const int n = w.state_dim(), m = w.input_dim();
  const IntervalBox xu{(Eigen::VectorXd(n + m) << x.lower, u.lower).finished(),
                       (Eigen::VectorXd(n + m) << x.upper, u.upper).finished()};
  const Eigen::MatrixXd p = PointsOf(xu, rng);
  const Eigen::MatrixXd values = w.EvaluateBatch(p.topRows(n), p.bottomRows(m));
  Eigen::VectorXd best = values.rowwise().maxCoeff();
  for (Eigen::Index k = kSamples; k < p.cols(); ++k) {  // the vertices, single-point
    best = best.cwiseMax(w.Evaluate(p.col(k).head(n), p.col(k).tail(m)));
  }
  return best;
}

TEST(DisturbanceUpperBound, NetworkBoundsSampledMaximum) {
  Rng rng(16);
  for (Activation hidden : kAll) {
    for (Activation out : {Activation::kReLU, Activation::kSoftplus}) {
      const NetworkDisturbanceBound w(RandomMlp({7, 16, 16, 5}, {hidden, hidden, out}, rng), 5, 2);
      for (int b = 0; b < 3; ++b) {
        const IntervalBox x = RandomBox(5, rng), u = RandomBox(2, rng);
        const Eigen::VectorXd upper = w.UpperBoundOverBox(x.lower, x.upper, u.lower, u.upper);
        const Eigen::VectorXd best = SampledMax(w, x, u, rng);
        for (Eigen::Index i = 0; i < 5; ++i) {
          EXPECT_GE(upper[i], best[i]) << ActivationName(hidden) << " box " << b << " " << i;
        }
        // The same as the interval bound of the net over [x; u].
        const Eigen::VectorXd lo = (Eigen::VectorXd(7) << x.lower, u.lower).finished();
        const Eigen::VectorXd hi = (Eigen::VectorXd(7) << x.upper, u.upper).finished();
        EXPECT_EQ(upper, PropagateInterval(w.net(), lo, hi).upper);
      }
    }
  }
}

TEST(DisturbanceUpperBound, SelectionReadsOnlyTheSelectedCoordinates) {
  Rng rng(17);
  const std::vector<int> sel = {0, 2, 5};  // x0, x2 and u0 of [x; u], n = 5, m = 2
  const Mlp net =
      RandomMlp({3, 12, 12, 5}, {Activation::kTanh, Activation::kReLU, Activation::kSoftplus}, rng);
  const NetworkDisturbanceBound w(net, 5, 2, sel);
  EXPECT_EQ(w.input_indices(), sel);
  EXPECT_EQ(w.selected_inputs(), sel);
  const Eigen::VectorXd x = RandomVector(5, -1, 1, rng), u = RandomVector(2, -1, 1, rng);
  EXPECT_EQ(w.Evaluate(x, u), net.Forward(Eigen::Vector3d(x[0], x[2], u[0])));
  auto uniform = [&]() { return rng.Uniform(-1, 1); };
  const Eigen::MatrixXd xs = Eigen::MatrixXd::NullaryExpr(5, 9, uniform);
  const Eigen::MatrixXd us = Eigen::MatrixXd::NullaryExpr(2, 9, uniform);
  const Eigen::MatrixXd batch = w.EvaluateBatch(xs, us);
  for (Eigen::Index k = 0; k < 9; ++k) {
    EXPECT_TRUE(CompareMatrices(batch.col(k), w.Evaluate(xs.col(k), us.col(k)), 1e-14));
  }
  // The Jacobian in [x; u]: zero columns for the unselected coordinates.
  const Eigen::MatrixXd jac = w.Jacobian(x, u, nullptr);
  const Eigen::VectorXd xu = (Eigen::VectorXd(7) << x, u).finished();
  EXPECT_TRUE(JacobiansAgree(
      jac,
      NumericJacobian([&](const Eigen::VectorXd& z) { return w.Evaluate(z.head(5), z.tail(2)); },
                      xu),
      1e-6));
  for (int c : {1, 3, 4, 6}) EXPECT_TRUE(jac.col(c).isZero(0.0)) << c;

  for (int b = 0; b < 3; ++b) {
    IntervalBox xb = RandomBox(5, rng);
    const IntervalBox ub = RandomBox(2, rng);
    const Eigen::VectorXd upper = w.UpperBoundOverBox(xb.lower, xb.upper, ub.lower, ub.upper);
    const Eigen::VectorXd best = SampledMax(w, xb, ub, rng);
    for (Eigen::Index i = 0; i < 5; ++i) EXPECT_GE(upper[i], best[i]) << b << " " << i;
    EXPECT_EQ(upper, PropagateInterval(net, Eigen::Vector3d(xb.lower[0], xb.lower[2], ub.lower[0]),
                                       Eigen::Vector3d(xb.upper[0], xb.upper[2], ub.upper[0]))
                         .upper);
    // An unselected coordinate's interval does not matter (but is still checked).
    xb.lower[1] -= 100;
    xb.upper[3] += 100;
    EXPECT_EQ(w.UpperBoundOverBox(xb.lower, xb.upper, ub.lower, ub.upper), upper);
    xb.lower[1] = xb.upper[1] + 1;
    EXPECT_THROW(w.UpperBoundOverBox(xb.lower, xb.upper, ub.lower, ub.upper), InputError);
  }
}

TEST(DisturbanceUpperBound, ConstantReturnsBAndChecksTheBox) {
  const Eigen::Vector3d b(0.1, 0.0, 2.5);
  const ConstantDisturbanceBound w(b, 2);
  EXPECT_TRUE(w.input_indices().empty());
  const Eigen::VectorXd xl = -Eigen::VectorXd::Ones(3), xh = Eigen::VectorXd::Ones(3);
  const Eigen::VectorXd ul = -Eigen::VectorXd::Ones(2), uh = Eigen::VectorXd::Ones(2);
  EXPECT_EQ(w.UpperBoundOverBox(xl, xh, ul, uh), Eigen::VectorXd(b));
  const std::string e = InputErrorOf([&] { w.UpperBoundOverBox(xl, xh, uh, ul); });
  EXPECT_NE(e.find("lower[0] = 1 > upper[0] = -1"), std::string::npos) << e;
  EXPECT_NE(e.find("box: u"), std::string::npos) << e;
  EXPECT_THROW(w.UpperBoundOverBox(xl.head(2), xh.head(2), ul, uh), InputError);
  Eigen::VectorXd nan = xh;
  nan[2] = std::nan("");
  EXPECT_THROW(w.UpperBoundOverBox(xl, nan, ul, uh), InputError);
}

TEST(DisturbanceUpperBound, NetworkChecksTheBox) {
  Rng rng(18);
  const NetworkDisturbanceBound w(RandomMlp({7, 5}, {Activation::kReLU}, rng), 5, 2);
  const Eigen::VectorXd xl = -Eigen::VectorXd::Ones(5), xh = Eigen::VectorXd::Ones(5);
  const Eigen::VectorXd ul = -Eigen::VectorXd::Ones(2), uh = Eigen::VectorXd::Ones(2);
  EXPECT_NO_THROW(w.UpperBoundOverBox(xl, xh, ul, uh));
  EXPECT_THROW(w.UpperBoundOverBox(xl, xh, ul, uh.head(1)), InputError);
  Eigen::VectorXd bad = xl;
  bad[4] = 2;
  const std::string e = InputErrorOf([&] { w.UpperBoundOverBox(bad, xh, ul, uh); });
  EXPECT_NE(e.find("lower[4] = 2 > upper[4] = 1"), std::string::npos) << e;
  EXPECT_NE(e.find("box: x"), std::string::npos) << e;
}

TEST(DisturbanceUpperBound, SelectionIsValidated) {
  Rng rng(19);
  auto make = [&](int in, std::vector<int> sel) {
    return InputErrorOf([&] {
      NetworkDisturbanceBound(RandomMlp({in, 5}, {Activation::kReLU}, rng), 5, 2, sel);
    });
  };
  EXPECT_EQ(make(3, {0, 2, 6}), "");
  EXPECT_NE(make(3, {0, 2, 7}).find("got 7 at position 2"), std::string::npos);
  EXPECT_NE(make(3, {-1, 2, 6}).find("got -1 at position 0"), std::string::npos);
  EXPECT_NE(make(3, {0, 3, 3}).find("got 3 at position 2"), std::string::npos);
  EXPECT_NE(make(3, {4, 2, 6}).find("got 2 at position 1"), std::string::npos);
  EXPECT_NE(make(2, {0, 2, 6}).find("must map 3 (the selected inputs) to n = 5"),
            std::string::npos);
  EXPECT_NE(make(6, {}).find("must map n + m = 7"), std::string::npos);
  // All of [x; u] in order is the same as no selection.
  const NetworkDisturbanceBound all(RandomMlp({7, 5}, {Activation::kReLU}, rng), 5, 2,
                                    {0, 1, 2, 3, 4, 5, 6});
  EXPECT_TRUE(all.selected_inputs().empty());
  EXPECT_EQ(all.input_indices(), (std::vector<int>{0, 1, 2, 3, 4, 5, 6}));
  const NetworkDisturbanceBound three(RandomMlp({7, 5}, {Activation::kReLU}, rng), 5, 2);
  EXPECT_EQ(three.input_indices(), all.input_indices());
}

}  // namespace
}  // namespace safed

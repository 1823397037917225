#include "verify/samples.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <exception>
#include <optional>
#include <string>
#include <thread>

#include "common/error.h"
#include "controller/feedback.h"
#include "controller/tube.h"
#include "verify/ccm.h"

namespace safed {

Eigen::VectorXd NearbyPoint(const Region& region, const Eigen::VectorXd& center, double radius,
                            Rng& rng) {
  constexpr int kAttempts = 10000;
  for (int attempt = 0; attempt < kAttempts; ++attempt) {
    const double r = attempt < 64 ? radius : radius / (1 << std::min(attempt - 63, 30));
    Eigen::VectorXd d(center.size());
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      const bool pinned = region.is_box() && region.lower()[i] == region.upper()[i];
      d[i] = pinned ? 0.0 : rng.Uniform(-r, r);
    }
    const Eigen::VectorXd p = center + d;
    if (d.norm() > 0 && region.Contains(p)) return p;
  }
  throw InputError("no point of the domain found near a sampled point (domain too thin?)",
                   "pair sampling");
}

namespace {

void CheckModelDomain(const ModelBundle& model, const TrustedDomain& domain) {
  if (domain.x.dim() != model.nx || domain.u.dim() != model.nu) {
    throw InputError("trusted domain has dimensions " + std::to_string(domain.x.dim()) + " x " +
                         std::to_string(domain.u.dim()) + ", the model " +
                         std::to_string(model.nx) + " x " + std::to_string(model.nu),
                     model.dir);
  }
}

}  // namespace

bool SamplingOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (num_threads < 1 || num_threads > 256) return fail("num_threads must be in [1, 256]");
  if (!(pair_radius > 0)) return fail("pair_radius must be > 0");
  if (!(std::isfinite(delta_u_radius) && delta_u_radius > 0)) {
    return fail("delta_u_radius must be finite and > 0, got " + std::to_string(delta_u_radius));
  }
  if (!(std::isfinite(phi) && phi >= 0))
    return fail("phi must be finite and >= 0, got " + std::to_string(phi));
  return geodesic.IsValid(error);
}

std::vector<double> ParallelSamples(std::int64_t count, std::uint64_t seed, std::uint64_t stream,
                                    int num_threads, const std::function<double(Rng&)>& f) {
  SAFED_CHECK(count >= 0 && num_threads >= 1, "ParallelSamples arguments");
  std::vector<double> out(static_cast<std::size_t>(count));
  // An exception in any worker is kept and rethrown after every thread has joined.
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(num_threads));
  auto work = [&](int t) {
    try {
      for (std::int64_t i = t; i < count; i += num_threads) {
        Rng rng(StreamSeed(seed, stream, static_cast<std::uint64_t>(i)));
        out[static_cast<std::size_t>(i)] = f(rng);
      }
    } catch (...) {
      errors[static_cast<std::size_t>(t)] = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  try {
    for (int t = 1; t < num_threads; ++t) threads.emplace_back(work, t);
  } catch (...) {
    errors[0] = std::current_exception();  // could not start a thread: run nothing more
  }
  if (!errors[0]) work(0);
  for (auto& th : threads) th.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return out;
}

PhiSamples SamplePhi(const ModelBundle& model, const Dataset& validation,
                     const TrustedDomain& domain) {
  CheckModelDomain(model, domain);
  if (validation.x.cols() != model.nx || validation.u.cols() != model.nu) {
    throw InputError("validation data dimensions do not match the model", validation.source);
  }
  PhiSamples s;
  for (Eigen::Index r = 0; r < validation.size(); ++r) {
    const Eigen::VectorXd x = validation.x.row(r).transpose(), u = validation.u.row(r).transpose();
    if (!domain.Contains(x, u)) {
      ++s.rows_outside_domain;
      continue;
    }
    const Eigen::VectorXd err =
        (validation.xdot.row(r).transpose() - model.dynamics->Evaluate(x, u)).cwiseAbs();
    s.values.push_back((err - model.disturbance->Evaluate(x, u)).maxCoeff());
  }
  return s;
}

C1Probe::C1Probe(const ModelBundle& model) : model_(model) {
  if (!model.dynamics->g_is_constant()) {
    throw InputError("C1 sampling needs dynamics with a constant g", model.dir);
  }
  g_perp_ = AnnihilatorOfG(model.dynamics->G(Eigen::VectorXd::Zero(model.nx)));
}

double C1Probe::operator()(const Eigen::VectorXd& x) const {
  const LinearFeedbackGain* gain = model_.gain.get();
  return gain ? MaxEigenvalueClosedLoopC1(*model_.dynamics, *model_.metric, *gain, model_.lambda, x)
              : MaxEigenvalueC1(*model_.dynamics, *model_.metric, model_.lambda, x, g_perp_);
}

std::vector<double> SampleC1(const ModelBundle& model, const TrustedDomain& domain,
                             std::int64_t count, const SamplingOptions& options) {
  CheckModelDomain(model, domain);
  const C1Probe c1(model);
  return ParallelSamples(count, options.seed, static_cast<std::uint64_t>(ConstantStream::kC1),
                         options.num_threads, [&](Rng& rng) { return c1(domain.x.Sample(rng)); });
}

std::vector<double> C1AtVertices(const ModelBundle& model, const TrustedDomain& domain) {
  CheckModelDomain(model, domain);
  const C1Probe c1(model);
  std::vector<double> values;
  if (model.nx > kMaxVertexCheckDim) return values;
  const Eigen::VectorXd lower = domain.x.bounding_lower(), upper = domain.x.bounding_upper();
  Eigen::VectorXd x(model.nx);
  for (std::uint32_t bits = 0; bits < (std::uint32_t{1} << model.nx); ++bits) {
    for (int i = 0; i < model.nx; ++i) x[i] = ((bits >> i) & 1u) ? upper[i] : lower[i];
    if (domain.x.Contains(x)) values.push_back(c1(x));
  }
  return values;
}

std::vector<double> SampleDeltaU(const ModelBundle& model, const TrustedDomain& domain,
                                 std::int64_t count, const SamplingOptions& options) {
  CheckModelDomain(model, domain);
  const GeodesicSolver solver(*model.metric, options.geodesic);
  return ParallelSamples(
      count, options.seed, static_cast<std::uint64_t>(ConstantStream::kDeltaU), options.num_threads,
      [&](Rng& rng) {
        const Eigen::VectorXd x_star = domain.x.Sample(rng), u_star = domain.u.Sample(rng);
        const Eigen::VectorXd x = NearbyPoint(domain.x, x_star, options.delta_u_radius, rng);
        const Geodesic g = solver.Solve(x_star, x);
        const FeedbackResult fb =
            MinNormFeedback(*model.dynamics, *model.metric, g, x_star, u_star, x, model.lambda);
        if (!fb.feasible) return std::numeric_limits<double>::infinity();
        return fb.u_fb.norm() / (x - x_star).norm();
      });
}

namespace {

// The factor field Theta(x) = U T(theta)^T (U^T U = P^-1 for a rotation-invariant metric,
// U^T U = M and T = I for a constant one): Theta^T Theta = M at every x, and smooth in x.
struct SmoothFactor {
  Eigen::MatrixXd u, u_inv;
  std::optional<PlanarFrame> planar;  // set for a rotation-invariant metric
};

bool LocalLipschitzApplies(const Metric& metric) {
  return metric.is_constant() || metric.planar_frame().has_value();
}

SmoothFactor MakeSmoothFactor(const Metric& metric) {
  SmoothFactor f;
  f.planar = metric.planar_frame();
  const Eigen::MatrixXd m0 = f.planar ? Eigen::MatrixXd(f.planar->p.inverse())
                                      : metric.M(Eigen::VectorXd::Zero(metric.dim()));
  const Eigen::MatrixXd sym = 0.5 * (m0 + m0.transpose());
  f.u = sym.llt().matrixU();
  f.u_inv = f.u.inverse();
  return f;
}

double SpectralNorm(const Eigen::MatrixXd& a) {
  return Eigen::JacobiSVD<Eigen::MatrixXd>(a).singularValues()(0);
}

// The local Lipschitz constant of b at (x, u) with respect to ||Theta dx|| + ||du||. With the
// box (Q, v') of TubeDisturbanceBox (constant metric: Q = M, v' = v = w + phi; rotation-
// invariant: Q = P^-1, v' the enclosure, which depends on (x, u) only through w), b is
// ||y||, y = U (s.v'(x, u)), U^T U = Q, near (x, u) (s the maximising vertex), with gradient
// g = J^T y / ||y|| (J the Jacobian of y), and
// sup over (dx, du) of |g_x dx + g_u du| / (|Theta dx| + |du|) = max(|Theta^-T g_x|, |g_u|),
// |Theta^-T g|^2 = g^T W(x) g. Where b = 0 or the enclosure's planar norm is 0 (not
// differentiable), the bound sqrt(2) ||U|| max(||J_w,x Theta^-1||, ||J_w,u||): |b - b'| <=
// ||U|| ||v' - v'_2|| and ||v' - v'_2|| <= sqrt(2) ||w - w_2||.
double LocalLipschitz(const ModelBundle& model, const SmoothFactor& f, const Eigen::VectorXd& x,
                      const Eigen::VectorXd& u, double phi) {
  const int n = model.nx, m = model.nu;
  Eigen::VectorXd w;
  // d w / d(x, u): zero columns where w does not read (all of them for a constant w).
  const Eigen::MatrixXd jw = model.disturbance->Jacobian(x, u, &w);
  if (jw.isZero(0.0)) return 0.0;  // b depends on (x, u) only through w
  const Eigen::VectorXd v = w.array() + phi;
  const DisturbanceBox box = TubeDisturbanceBox(*model.metric, x, v);
  Eigen::VectorXd s;
  const double b = MaxMNormOverBox(box.m, box.half_widths, &s);
  Eigen::MatrixXd jv = jw;  // d v' / d(x, u)
  bool smooth = b > 0;
  if (f.planar) {
    const int px = f.planar->px, py = f.planar->py;
    const double rho = box.half_widths[px];
    if (rho > 0) {
      const Eigen::RowVectorXd row = (v[px] * jw.row(px) + v[py] * jw.row(py)) / rho;
      jv.row(px) = row;
      jv.row(py) = row;
    } else {
      smooth = false;
    }
  }
  if (!smooth) {
    Eigen::MatrixXd tt = Eigen::MatrixXd::Identity(n, n);  // T(theta)^T
    if (f.planar) tt = f.planar->T(x, n).transpose();
    const Eigen::MatrixXd theta_inv = tt.transpose() * f.u_inv;  // (U T^T)^-1
    return std::sqrt(2.0) * SpectralNorm(f.u) *
           std::max(SpectralNorm(jw.leftCols(n) * theta_inv), SpectralNorm(jw.rightCols(m)));
  }
  const Eigen::VectorXd y = f.u * s.cwiseProduct(box.half_widths);
  const Eigen::MatrixXd jy = f.u * s.asDiagonal() * jv;
  const Eigen::VectorXd g = jy.transpose() * y / y.norm();
  const Eigen::VectorXd gx = g.head(n), gu = g.tail(m);
  return std::max(std::sqrt(std::max(gx.dot(model.metric->W(x) * gx), 0.0)), gu.norm());
}

}  // namespace

bool LThetaWIsLocal(const ModelBundle& model) { return LocalLipschitzApplies(*model.metric); }

std::vector<double> SampleLThetaW(const ModelBundle& model, const TrustedDomain& domain,
                                  std::int64_t count, const SamplingOptions& options) {
  CheckModelDomain(model, domain);
  if (LocalLipschitzApplies(*model.metric)) {
    const SmoothFactor f = MakeSmoothFactor(*model.metric);
    return ParallelSamples(
        count, options.seed, static_cast<std::uint64_t>(ConstantStream::kLThetaW),
        options.num_threads, [&](Rng& rng) {
          const Eigen::VectorXd x = domain.x.Sample(rng), u = domain.u.Sample(rng);
          return LocalLipschitz(model, f, x, u, options.phi);
        });
  }
  return ParallelSamples(
      count, options.seed, static_cast<std::uint64_t>(ConstantStream::kLThetaW),
      options.num_threads, [&](Rng& rng) {
        const Eigen::VectorXd x = domain.x.Sample(rng), u = domain.u.Sample(rng);
        const Eigen::VectorXd x2 = NearbyPoint(domain.x, x, options.pair_radius, rng);
        const Eigen::VectorXd u2 = NearbyPoint(domain.u, u, options.pair_radius, rng);
        const double b1 = TubeDisturbanceTerm(*model.metric, *model.disturbance, x, u, options.phi);
        const double b2 =
            TubeDisturbanceTerm(*model.metric, *model.disturbance, x2, u2, options.phi);
        const Eigen::VectorXd dx = x2 - x;
        const double d = std::sqrt(dx.dot(model.metric->M(0.5 * (x + x2)) * dx));
        return std::abs(b1 - b2) / (d + (u2 - u).norm());
      });
}

std::vector<double> SampleLambdaMinM(const ModelBundle& model, const TrustedDomain& domain,
                                     std::int64_t count, const SamplingOptions& options) {
  CheckModelDomain(model, domain);
  return ParallelSamples(
      count, options.seed, static_cast<std::uint64_t>(ConstantStream::kLambdaMinM),
      options.num_threads,
      [&](Rng& rng) { return model.metric->MEigenvalues(domain.x.Sample(rng))[0]; });
}

double MaxOrthogonalityResidual(const ModelBundle& model, const TrustedDomain& domain,
                                std::int64_t count, const SamplingOptions& options) {
  CheckModelDomain(model, domain);
  if (!model.dynamics->g_is_constant()) {
    throw InputError("the orthogonality check needs dynamics with a constant g", model.dir);
  }
  const Eigen::MatrixXd g_perp = AnnihilatorOfG(model.dynamics->G(Eigen::VectorXd::Zero(model.nx)));
  const std::vector<double> r =
      ParallelSamples(count, options.seed, /*stream=*/5, options.num_threads, [&](Rng& rng) {
        // The closed-loop condition needs d_{g^j} W = 0 itself, the CCM's only on g_perp.
        const Eigen::VectorXd x = domain.x.Sample(rng);
        return model.gain ? FullOrthogonalityResidual(*model.dynamics, *model.metric, x)
                          : OrthogonalityResidual(*model.dynamics, *model.metric, x, g_perp);
      });
  return r.empty() ? 0.0 : *std::max_element(r.begin(), r.end());
}

}  // namespace safed

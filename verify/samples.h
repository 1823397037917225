// Samples of the random variables whose maxima (or minimum) are the five certified constants
// (docs/method.md, item 4). Each generator returns one value per sample; the EVT
// engine turns batch maxima of them into psi-confidence bounds. Each constant uses its own
// stream of the run's seed, so the five sample sets are independent (joint confidence psi^5).
//
//   phi           Z = max_k (|xdot - hhat(x,u)| - w(x,u))_k over validation rows inside D
//   C1bar         lambda_max(C1(x)), x ~ D_x                                  (verify/ccm.h)
//   delta_u       ||u_fb|| / ||x - x*||, x* ~ D_x, u* ~ D_u, x ~ D_x within `delta_u_radius` of
//                 x* (sup norm; the certificate's deltaURadius: delta_u holds only there)
//   L_Thetaw      the Lipschitz constant, with respect to d(x,x') + ||u - u'||, of the tube's
//                 disturbance term b(x,u) = sup over |d| <= w(x,u) + phi 1 of ||Theta(x) d||
//                 (controller/tube.h TubeDisturbanceTerm, with its rotation-invariant
//                 enclosure for a rotation-invariant metric; phi the certified value, passed
//                 in SamplingOptions::phi; the paper's Theta w, see tube.h for why the scalar).
//                 Constant and rotation-invariant metrics (LThetaWIsLocal): the local constant
//                 at (x,u) ~ D, max(||Theta^-T g_x||, ||g_u||) with g the exact gradient of b,
//                 that is of ||U (s.v')|| at the maximising vertex s of the box (b equals it
//                 near (x,u) unless two vertices tie, a null set but where the tied terms are
//                 the same function); the Lipschitz constant over a length space is the
//                 supremum of the local ones. Other metrics: the slope
//                 |b(x,u) - b(x',u')| / (d + ||u - u'||) of pairs within
//                 `pair_radius`, d approximated by the local Riemannian length
//                 sqrt(dx^T M(mid) dx) at the midpoint (second-order accurate), and a random
//                 direction is seldom the steepest one, so those samples approach the supremum
//                 slowly
//   lambda_min(M) lambda_min(M(x)), x ~ D_x (its minimum is bounded from below)
//
// Parallel over `num_threads`; sample i always uses Rng(StreamSeed(seed, stream, i)), so the
// output is identical for any thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "controller/geodesic.h"
#include "datasets/dataset.h"
#include "domain/domain.h"
#include "models/bundle.h"

namespace safed {

enum class ConstantStream : std::uint64_t { kC1 = 1, kDeltaU = 2, kLThetaW = 3, kLambdaMinM = 4 };

struct SamplingOptions {
  std::uint64_t seed = 0;
  int num_threads = 2;
  double pair_radius = 0.05;     // for L_Thetaw pairs (state units)
  double delta_u_radius = 0.05;  // delta_u pairs: |x - x*|_inf <= this (state units)
  GeodesicOptions geodesic;      // the controller's geodesic, for delta_u
  double phi = 0.0;              // the certified phi, in L_Thetaw's disturbance term (>= 0)
  bool IsValid(std::string* error) const;
};

// Runs f(rng) for i = 0..count-1 with Rng(StreamSeed(seed, stream, i)), in parallel.
std::vector<double> ParallelSamples(std::int64_t count, std::uint64_t seed, std::uint64_t stream,
                                    int num_threads, const std::function<double(Rng&)>& f);

struct PhiSamples {
  std::vector<double> values;  // one per validation row inside D, in file order
  std::int64_t rows_outside_domain = 0;
};
PhiSamples SamplePhi(const ModelBundle& model, const Dataset& validation,
                     const TrustedDomain& domain);

// A point of `region` within `radius` of `center` in the sup norm (|p - center|_inf <= radius),
// p != center, by rejection: uniform on the cube around `center` intersected with the region
// for the first 64 draws, then on cubes halving in size. Coordinates where a box region has
// zero width are not perturbed. Throws InputError when no point is found (the region is too
// thin around `center`). The pairs of delta_u and L_Thetaw.
Eigen::VectorXd NearbyPoint(const Region& region, const Eigen::VectorXd& center, double radius,
                            Rng& rng);

// The largest eigenvalue of C1 (the closed-loop condition with the model's gain, the CCM
// condition otherwise) at each vertex of the bounding box of D_x that lies in D_x, in the order
// of the vertices' bit patterns (bit i set: coordinate i at its upper bound). No vertex check
// above kMaxVertexCheckDim states (empty result). Deterministic; the vertices are where a
// maximum on the boundary of a box sits and uniform samples are thinnest.
inline constexpr int kMaxVertexCheckDim = 16;
std::vector<double> C1AtVertices(const ModelBundle& model, const TrustedDomain& domain);

// lambda_max(C1(x)) of the model: the bounded-gain controller's closed-loop condition with its
// gain, the min-norm controller's CCM condition otherwise (verify/ccm.h). Throws InputError for
// dynamics whose g is not constant. Thread-safe; `model` must outlive it.
class C1Probe {
 public:
  explicit C1Probe(const ModelBundle& model);
  double operator()(const Eigen::VectorXd& x) const;

 private:
  const ModelBundle& model_;
  Eigen::MatrixXd g_perp_;
};

std::vector<double> SampleC1(const ModelBundle& model, const TrustedDomain& domain,
                             std::int64_t count, const SamplingOptions& options);
std::vector<double> SampleDeltaU(const ModelBundle& model, const TrustedDomain& domain,
                                 std::int64_t count, const SamplingOptions& options);
std::vector<double> SampleLThetaW(const ModelBundle& model, const TrustedDomain& domain,
                                  std::int64_t count, const SamplingOptions& options);
// True when SampleLThetaW samples the local constant (constant or rotation-invariant metric).
bool LThetaWIsLocal(const ModelBundle& model);

std::vector<double> SampleLambdaMinM(const ModelBundle& model, const TrustedDomain& domain,
                                     std::int64_t count, const SamplingOptions& options);

// The largest orthogonality residual over `count` states of D_x (a check, not a constant).
double MaxOrthogonalityResidual(const ModelBundle& model, const TrustedDomain& domain,
                                std::int64_t count, const SamplingOptions& options);

}  // namespace safed

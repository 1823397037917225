// A search for the largest C1 of a bundle over its trusted domain D_x, to compare the
// statistics with: the largest lambda_max(C1(x)) over `samples` uniform states (the certifier's
// own stream is not used), then a compass search (step halving, inside D_x) from each of the
// `top` largest and from the largest vertex of D_x. What it finds is a lower bound of the true
// supremum: when it is >= 0 the contraction condition fails somewhere in D_x and a refusal of C1bar
// is right; when it stays below a certified C1bar the certificate is not contradicted. Not run by
// ctest.
//
//   build/bench/c1_sup_search BUNDLE_DIR [samples=400000] [top=20] [seed=1]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/rng.h"
#include "verify/certify.h"
#include "verify/samples.h"

namespace {

// Compass search from x inside `region`: each coordinate +-step, the best improvement taken,
// the step halved when none improves, until it is below 1e-7 of the box's width.
double Climb(const safed::C1Probe& c1, const safed::Region& region, Eigen::VectorXd x,
             Eigen::VectorXd* best) {
  const Eigen::VectorXd width = region.bounding_upper() - region.bounding_lower();
  double value = c1(x);
  for (double step = 0.02; step > 1e-7;) {
    bool improved = false;
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      for (double sign : {-1.0, 1.0}) {
        Eigen::VectorXd y = x;
        y[i] += sign * step * width[i];
        if (!region.Contains(y)) continue;
        const double v = c1(y);
        if (v > value) value = v, x = y, improved = true;
      }
    }
    if (!improved) step *= 0.5;
  }
  *best = x;
  return value;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s BUNDLE_DIR [samples] [top] [seed]\n", argv[0]);
    return 2;
  }
  const safed::ModelBundle model = safed::LoadModelBundle(argv[1]);
  const long samples = argc > 2 ? std::atol(argv[2]) : 400000;
  const int top = argc > 3 ? std::atoi(argv[3]) : 20;
  safed::Rng rng(argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 1);
  const safed::TrustedDomain domain = safed::DomainOfBundle(model);
  const safed::C1Probe c1(model);
  std::vector<std::pair<double, Eigen::VectorXd>> found;
  for (long k = 0; k < samples; ++k) {
    Eigen::VectorXd x = domain.x.Sample(rng);
    found.emplace_back(c1(x), std::move(x));
    if (static_cast<int>(found.size()) > 4 * top) {
      std::nth_element(found.begin(), found.begin() + top, found.end(),
                       [](const auto& a, const auto& b) { return a.first > b.first; });
      found.resize(top);
    }
  }
  std::sort(found.begin(), found.end(),
            [](const auto& a, const auto& b) { return a.first > b.first; });
  found.resize(std::min<std::size_t>(found.size(), top));
  std::printf("largest lambda_max(C1) over %ld uniform states of D_x: %.6f\n", samples,
              found.front().first);
  double overall = found.front().first;
  Eigen::VectorXd argmax = found.front().second;
  for (const auto& [v, x] : found) {
    Eigen::VectorXd at;
    const double climbed = Climb(c1, domain.x, x, &at);
    std::printf("  from %.6f: %.6f\n", v, climbed);
    if (climbed > overall) overall = climbed, argmax = at;
  }
  // The vertices of D_x (verify/samples.h C1AtVertices, the certifier's vertex check), each
  // climbed from as well: a maximum on the boundary of the box is where uniform samples are
  // thinnest.
  const std::vector<double> at_vertices = safed::C1AtVertices(model, domain);
  if (at_vertices.size() == (std::size_t{1} << model.nx)) {  // a box: vertex k has bit pattern k
    const Eigen::VectorXd lo = domain.x.bounding_lower(), hi = domain.x.bounding_upper();
    std::size_t best = 0;
    for (std::size_t k = 1; k < at_vertices.size(); ++k) {
      if (at_vertices[k] > at_vertices[best]) best = k;
    }
    Eigen::VectorXd vertex(model.nx), at;
    for (int i = 0; i < model.nx; ++i) vertex[i] = ((best >> i) & 1u) ? hi[i] : lo[i];
    const double climbed = Climb(c1, domain.x, vertex, &at);
    std::printf("largest at the %zu vertices of D_x: %.6f, climbed to %.6f\n", at_vertices.size(),
                at_vertices[best], climbed);
    if (climbed > overall) overall = climbed, argmax = at;
  }
  std::printf("largest found: %.6f at x = [", overall);
  for (Eigen::Index i = 0; i < argmax.size(); ++i) std::printf(i ? ", %.6g" : "%.6g", argmax[i]);
  std::printf("]\n");
  return 0;
}

// The only translation unit that includes nanoflann for the trusted domain.
#include "domain/domain.h"

#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <vector>

#include "common/error.h"

namespace safed {

using KdTree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXd>;

struct Region::Impl {
  bool box = true;
  Eigen::VectorXd lower, upper;
  Eigen::MatrixXd centers;
  double radius = 0.0;
  std::unique_ptr<KdTree> tree;
};

Region::Region(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Region::Region(Region&&) noexcept = default;
Region& Region::operator=(Region&&) noexcept = default;
Region::~Region() = default;

Region Region::MakeBox(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  if (lower.size() == 0 || lower.size() != upper.size() || !lower.allFinite() ||
      !upper.allFinite() || (lower.array() > upper.array()).any()) {
    throw InputError("a box needs finite lower <= upper of equal size", "domain");
  }
  auto impl = std::make_unique<Impl>();
  impl->lower = lower;
  impl->upper = upper;
  return Region(std::move(impl));
}

Region Region::MakeBallUnion(const Eigen::MatrixXd& centers, double radius) {
  if (centers.rows() == 0 || centers.cols() == 0 || !centers.allFinite()) {
    throw InputError("a ball union needs at least one finite centre", "domain");
  }
  if (!(radius > 0) || !std::isfinite(radius)) {
    throw InputError("ball radius must be positive and finite, got " + std::to_string(radius),
                     "domain");
  }
  auto impl = std::make_unique<Impl>();
  impl->box = false;
  impl->centers = centers;
  impl->radius = radius;
  impl->lower = centers.colwise().minCoeff().transpose().array() - radius;
  impl->upper = centers.colwise().maxCoeff().transpose().array() + radius;
  impl->tree = std::make_unique<KdTree>(centers.cols(), std::cref(impl->centers), 16);
  impl->tree->index->buildIndex();
  return Region(std::move(impl));
}

bool Region::is_box() const { return impl_->box; }
int Region::dim() const { return static_cast<int>(impl_->lower.size()); }
const Eigen::VectorXd& Region::lower() const { return impl_->lower; }
const Eigen::VectorXd& Region::upper() const { return impl_->upper; }
const Eigen::MatrixXd& Region::centers() const { return impl_->centers; }
double Region::radius() const { return impl_->radius; }

double Region::NearestCenterDistance(const Eigen::VectorXd& p) const {
  SAFED_CHECK(!impl_->box && p.size() == dim(), "NearestCenterDistance on a ball union");
  Eigen::Index index = 0;
  double dist2 = 0.0;
  impl_->tree->index->knnSearch(p.data(), 1, &index, &dist2);
  return std::sqrt(dist2);
}

bool Region::Contains(const Eigen::VectorXd& p) const {
  SAFED_CHECK(p.size() == dim(), "Region::Contains dimension");
  if (impl_->box) {
    return (p.array() >= impl_->lower.array()).all() && (p.array() <= impl_->upper.array()).all();
  }
  return NearestCenterDistance(p) <= impl_->radius;
}

bool Region::ContainsBall(const Eigen::VectorXd& c, double r) const {
  SAFED_CHECK(c.size() == dim() && r >= 0, "Region::ContainsBall arguments");
  if (impl_->box) {
    return (c.array() - r >= impl_->lower.array()).all() &&
           (c.array() + r <= impl_->upper.array()).all();
  }
  return NearestCenterDistance(c) + r <= impl_->radius;
}

Eigen::VectorXd Region::Sample(Rng& rng) const {
  const int d = dim();
  Eigen::VectorXd p(d);
  if (impl_->box) {
    for (int i = 0; i < d; ++i) p[i] = rng.Uniform(impl_->lower[i], impl_->upper[i]);
    return p;
  }
  const Eigen::Index k = static_cast<Eigen::Index>(rng.UniformIndex(impl_->centers.rows()));
  // Uniform in the ball by rejection from its bounding cube (acceptance >= 1.6 % up to d = 10).
  while (true) {
    for (int i = 0; i < d; ++i) p[i] = rng.Uniform(-1.0, 1.0);
    if (p.squaredNorm() <= 1.0) break;
  }
  return impl_->centers.row(k).transpose() + impl_->radius * p;
}

nlohmann::json Region::ToJson() const {
  auto vec = [](const Eigen::VectorXd& v) {
    return std::vector<double>(v.data(), v.data() + v.size());
  };
  if (impl_->box)
    return {{"kind", "box"}, {"lower", vec(impl_->lower)}, {"upper", vec(impl_->upper)}};
  nlohmann::json centers = nlohmann::json::array();
  for (Eigen::Index i = 0; i < impl_->centers.rows(); ++i) {
    centers.push_back(vec(impl_->centers.row(i).transpose()));
  }
  return {{"kind", "ball_union"}, {"radius", impl_->radius}, {"centers", centers}};
}

Region Region::FromJson(const nlohmann::json& j, const std::string& where) {
  auto vec = [&](const nlohmann::json& a) {
    if (!a.is_array()) throw InputError("expected an array of numbers", where);
    Eigen::VectorXd v(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!a[i].is_number()) throw InputError("expected an array of numbers", where);
      v[i] = a[i].get<double>();
    }
    return v;
  };
  if (!j.is_object() || !j.contains("kind") || !j["kind"].is_string()) {
    throw InputError("domain region needs a 'kind'", where);
  }
  if (j["kind"] == "box" && j.contains("lower") && j.contains("upper")) {
    return MakeBox(vec(j["lower"]), vec(j["upper"]));
  }
  if (j["kind"] == "ball_union" && j.contains("radius") && j["radius"].is_number() &&
      j.contains("centers") && j["centers"].is_array() && !j["centers"].empty()) {
    const auto& cs = j["centers"];
    const Eigen::VectorXd first = vec(cs[0]);
    Eigen::MatrixXd centers(cs.size(), first.size());
    for (std::size_t i = 0; i < cs.size(); ++i) {
      const Eigen::VectorXd c = vec(cs[i]);
      if (c.size() != first.size()) throw InputError("ball centres differ in dimension", where);
      centers.row(i) = c.transpose();
    }
    return MakeBallUnion(centers, j["radius"].get<double>());
  }
  throw InputError("domain region must be a box (lower, upper) or a ball_union (radius, centers)",
                   where);
}

double PercentileRadius(const Eigen::MatrixXd& training, const Eigen::MatrixXd& validation,
                        double quantile) {
  if (training.rows() == 0 || validation.rows() == 0 || training.cols() != validation.cols()) {
    throw InputError("percentile rule needs training and validation points of equal dimension",
                     "domain");
  }
  if (!(quantile > 0 && quantile <= 1)) throw InputError("quantile must be in (0, 1]", "domain");
  const KdTree tree(training.cols(), std::cref(training), 16);
  tree.index->buildIndex();
  std::vector<double> dists(validation.rows());
  for (Eigen::Index i = 0; i < validation.rows(); ++i) {
    const Eigen::VectorXd q = validation.row(i).transpose();
    Eigen::Index index = 0;
    double dist2 = 0.0;
    tree.index->knnSearch(q.data(), 1, &index, &dist2);
    dists[i] = std::sqrt(dist2);
  }
  // The empirical quantile: the ceil(q N)-th smallest distance.
  const std::size_t k = static_cast<std::size_t>(std::ceil(quantile * dists.size())) - 1;
  std::nth_element(dists.begin(), dists.begin() + k, dists.end());
  return dists[k];
}

Eigen::VectorXd Region::bounding_lower() const {
  return is_box() ? lower() : Eigen::VectorXd(lower().array() - radius());
}
Eigen::VectorXd Region::bounding_upper() const {
  return is_box() ? upper() : Eigen::VectorXd(upper().array() + radius());
}

}  // namespace safed

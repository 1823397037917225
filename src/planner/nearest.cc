#include "planner/nearest.h"

#include <limits>
#include <nanoflann.hpp>

#include "common/error.h"

namespace safed::planner {
namespace {

// The projected, weighted coordinates of the nodes, row after row (nanoflann's dataset).
struct Cloud {
  int dim = 0;
  std::vector<double> coords;
  std::size_t kdtree_get_point_count() const { return dim ? coords.size() / dim : 0; }
  double kdtree_get_pt(std::size_t i, std::size_t k) const { return coords[i * dim + k]; }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox&) const {
    return false;
  }
};

using Forest =
    nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud,
                                               -1, std::size_t>;

std::vector<double> UnitWeights(const std::vector<int>& indices, std::vector<double> weights) {
  if (weights.empty()) weights.assign(indices.size(), 1.0);
  return weights;
}

void Project(const std::vector<int>& indices, const std::vector<double>& weights,
             const Eigen::VectorXd& x, double* out) {
  for (std::size_t k = 0; k < indices.size(); ++k) {
    SAFED_CHECK(indices[k] >= 0 && indices[k] < x.size(), "nearest-neighbour index out of range");
    out[k] = weights[k] * x[indices[k]];
  }
}

}  // namespace

struct NearestIndex::Impl {
  std::vector<int> indices;
  std::vector<double> weights;
  std::vector<bool> active;
  std::size_t num_active = 0;
  Cloud cloud;
  std::unique_ptr<Forest> forest;
};

NearestIndex::NearestIndex(std::vector<int> indices, std::vector<double> weights,
                           std::size_t capacity)
    : impl_(std::make_unique<Impl>()) {
  SAFED_CHECK(!indices.empty(), "nearest-neighbour coordinates must not be empty");
  weights = UnitWeights(indices, std::move(weights));
  SAFED_CHECK(weights.size() == indices.size(), "one weight per nearest-neighbour coordinate");
  for (double w : weights) SAFED_CHECK(w > 0, "nearest-neighbour weights must be positive");
  impl_->indices = std::move(indices);
  impl_->weights = std::move(weights);
  impl_->cloud.dim = static_cast<int>(impl_->indices.size());
  impl_->forest = std::make_unique<Forest>(impl_->cloud.dim, impl_->cloud,
                                           nanoflann::KDTreeSingleIndexAdaptorParams(10),
                                           std::max<std::size_t>(capacity, 2));
}

NearestIndex::~NearestIndex() = default;

void NearestIndex::Add(const Eigen::VectorXd& x) {
  const std::size_t id = size();
  impl_->cloud.coords.resize((id + 1) * impl_->cloud.dim);
  Project(impl_->indices, impl_->weights, x, &impl_->cloud.coords[id * impl_->cloud.dim]);
  impl_->forest->addPoints(id, id);
  impl_->active.push_back(true);
  ++impl_->num_active;
}

void NearestIndex::Remove(int id) {
  SAFED_CHECK(id >= 0 && static_cast<std::size_t>(id) < size() && impl_->active[id],
              "removing a node that is not in the index");
  impl_->forest->removePoint(static_cast<std::size_t>(id));
  impl_->active[id] = false;
  --impl_->num_active;
}

std::size_t NearestIndex::size() const { return impl_->cloud.kdtree_get_point_count(); }

std::size_t NearestIndex::active_size() const { return impl_->num_active; }

int NearestIndex::Nearest(const Eigen::VectorXd& x, double* squared_distance) const {
  SAFED_CHECK(active_size() > 0, "nearest neighbour of an empty tree");
  // The projected query on the stack for the usual few coordinates (no allocation).
  constexpr std::size_t kStack = 16;
  double stack_q[kStack];
  std::vector<double> heap_q;
  double* q = stack_q;
  if (impl_->indices.size() > kStack) {
    heap_q.resize(impl_->indices.size());
    q = heap_q.data();
  }
  Project(impl_->indices, impl_->weights, x, q);
  std::size_t id = 0;
  double d2 = std::numeric_limits<double>::infinity();
  nanoflann::KNNResultSet<double, std::size_t> result(1);
  result.init(&id, &d2);
  impl_->forest->findNeighbors(result, q, nanoflann::SearchParams());
  if (squared_distance) *squared_distance = d2;
  return static_cast<int>(id);
}

double NearestIndex::SquaredDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const {
  double s = 0.0;
  for (std::size_t k = 0; k < impl_->indices.size(); ++k) {
    const double w = impl_->weights[k];
    const double d = w * a[impl_->indices[k]] - w * b[impl_->indices[k]];
    s += d * d;
  }
  return s;
}

int BruteForceNearest(const Eigen::MatrixXd& nodes, const std::vector<int>& indices,
                      const std::vector<double>& weights_in, const Eigen::VectorXd& x,
                      double* squared_distance, const std::vector<bool>& active) {
  SAFED_CHECK(active.empty() || static_cast<Eigen::Index>(active.size()) == nodes.rows(),
              "one active flag per node");
  const std::vector<double> weights = UnitWeights(indices, weights_in);
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < nodes.rows(); ++i) {
    if (!active.empty() && !active[i]) continue;
    double s = 0.0;
    for (std::size_t k = 0; k < indices.size(); ++k) {
      // The same arithmetic as the KD-tree's (projected coordinates first).
      const double d = weights[k] * nodes(i, indices[k]) - weights[k] * x[indices[k]];
      s += d * d;
    }
    if (best < 0 || s < best_d2) {
      best_d2 = s;
      best = static_cast<int>(i);
    }
  }
  if (squared_distance) *squared_distance = best_d2;
  return best;
}

}  // namespace safed::planner

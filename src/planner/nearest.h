// NearestNeighbor of paper Algorithm 1: the tree node closest to a sample in the weighted
// Euclidean distance on a chosen subset of state coordinates,
//   d(x, y)^2 = sum_k (weight_k (x[index_k] - y[index_k]))^2,
// kept in an incremental KD-tree (nanoflann's KDTreeSingleIndexDynamicAdaptor, a logarithmic
// forest of static trees, exact search). BruteForceNearest is the oracle the tests compare it
// with. Nodes can be retired (Remove: nanoflann's lazy deletion), after which no query
// returns them. Ties: any of the equidistant nodes may be returned (deterministically for the
// same sequence of insertions and removals).
// Thread safety: not thread-safe for concurrent Add; Nearest is const and reentrant between
// Adds.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace safed::planner {

class NearestIndex {
 public:
  // `indices` non-empty state coordinates, `weights` positive (same size, or empty: all 1).
  // `capacity` bounds the number of nodes (sizes the forest).
  NearestIndex(std::vector<int> indices, std::vector<double> weights, std::size_t capacity);
  ~NearestIndex();
  NearestIndex(const NearestIndex&) = delete;
  NearestIndex& operator=(const NearestIndex&) = delete;

  // Adds the node with the next id (0, 1, 2, ...) at full state `x`.
  void Add(const Eigen::VectorXd& x);
  // Retires node `id` (added, not yet removed): queries no longer return it.
  void Remove(int id);
  std::size_t size() const;         // nodes added
  std::size_t active_size() const;  // nodes added and not removed
  // Id of the nearest active node to full state `x` (requires active_size() > 0); its squared
  // weighted distance in `squared_distance` when non-null.
  int Nearest(const Eigen::VectorXd& x, double* squared_distance = nullptr) const;
  // The weighted squared distance between two full states.
  double SquaredDistance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Exhaustive search over the rows of `nodes` (full states) with the same metric, skipping rows
// whose `active` entry is false (when `active` is non-empty); returns the lowest index among
// the nearest, or -1 when no row is active.
int BruteForceNearest(const Eigen::MatrixXd& nodes, const std::vector<int>& indices,
                      const std::vector<double>& weights, const Eigen::VectorXd& x,
                      double* squared_distance = nullptr, const std::vector<bool>& active = {});

}  // namespace safed::planner

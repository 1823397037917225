// Model bundles: a folder with `model.json` and the component files (safetensors).
//
// model.json (format "safed-model/1"):
//   {"format": "safed-model/1", "system": "jackal", "nx": 5, "nu": 2,
//    "dynamics":    {"kind": "linear", "file": F}                  tensors A (n x n), B (n x m), c (n)
//                 | {"kind": "known_nominal"}                      (quad10d's paper model)
//                 | {"kind": "network_f_constant_g", "f": F, "g": F2}   F: an Mlp, F2: tensor g
//                 | {"kind": "network_f_network_g", "f": F, "g": F2}    both Mlps
//    "disturbance": {"kind": "network", "file": F} | {"kind": "constant", "file": F} (tensor b)
//    "metric":      {"kind": "constant", "file": F}                tensor W (n x n)
//                 | {"kind": "cholesky_network", "diag": F, "offdiag": F2,
//                    "input_indices": [...], "w_lb": x}
//                 | {"kind": "planar_rotation", "file": F,           tensor P (n x n)
//                    "position_indices": [i, j], "angle_index": k}  (models/planar_metric.h)
//    "lambda": 0.3277,
//    "files": {"<name>": "<sha256 hex>", ...},   every component file, and nothing else
//    "provenance": {...},                          free-form (training data digests, seeds, ...)
//    "domain": {"x": REGION, "u": REGION}}         optional: the trusted domain D the bundle is
//                                                  to be certified on (src/domain/domain.h JSON)
// Loading checks the format, every digest, every dimension and the orthogonality structure,
// and refuses a bundle that does not match with an InputError naming the file and the reason.
#pragma once

#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "models/components.h"

namespace safed {

inline constexpr const char* kModelFormat = "safed-model/1";

struct ModelBundle {
  std::string dir;
  std::string system;
  int nx = 0;
  int nu = 0;
  std::unique_ptr<Dynamics> dynamics;
  std::unique_ptr<DisturbanceBound> disturbance;
  std::unique_ptr<Metric> metric;
  double lambda = 0.0;  // contraction rate (1/s)
  std::map<std::string, std::string> file_sha256;  // component files, as listed and verified
  std::string manifest_sha256;                     // of model.json itself
  nlohmann::json provenance;
  nlohmann::json domain;  // null when the bundle names no trusted domain
  // True when the metric is constant, or when it depends only on unactuated states and
  // g = [0; G2] (its first nx - nu rows zero): then the orthogonality condition holds exactly.
  bool orthogonality_by_construction = false;
};

// Loads and verifies DIR/model.json and its files.
ModelBundle LoadModelBundle(const std::string& dir);

// Writes the component files and model.json (last) into `dir` (which must exist). Throws
// InputError for a component kind that cannot be stored or an unwritable folder.
void WriteModelBundle(const std::string& dir, const std::string& system,
                      const Dynamics& dynamics, const DisturbanceBound& disturbance,
                      const Metric& metric, double lambda,
                      const nlohmann::json& provenance = nlohmann::json::object(),
                      DType dtype = DType::kF64, const nlohmann::json& domain = nullptr);

// Matrices as safetensors tensors (row-major) and back; the reader checks the shape.
Tensor MatrixTensor(const Eigen::MatrixXd& m, DType dtype);
Eigen::MatrixXd TensorMatrix(const SafetensorsFile& file, const std::string& name,
                             std::int64_t rows, std::int64_t cols, const std::string& source);

}  // namespace safed

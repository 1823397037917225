// Model bundles: a folder with `model.json` and the component files (safetensors).
//
// model.json (format "safed-model/3"; docs/formats.md):
//   {"format": "safed-model/3", "system": {...}, "nx": 5, "nu": 2,
//    "system": the system's description (system/description.h, safed-system/1), so that the
//              bundle alone says how its data are read and what U is (nx, nu must match)
//    "dynamics":    {"kind": "linear", "file": F}                  tensors A (n x n), B (n x m), c
//    (n)
//                 | {"kind": "known_nominal"}                      (quad10d's paper model)
//                 | {"kind": "thrust_vector", "file": F,           tensors A_v (3 x 6), c (3)
//                    "gravity_mps2": g}              (models/thrust_vector.h; needs flat_gain)
//                 | {"kind": "network_f_constant_g", "f": F, "g": F2}   F: an Mlp, F2: tensor g
//                 | {"kind": "network_f_network_g", "f": F, "g": F2}    both Mlps
//    "disturbance": {"kind": "network", "file": F}                 an Mlp on all of [x; u]
//                 | {"kind": "network", "file": F, "inputs": [...]}   an Mlp on [x; u][inputs]
//                                                    (indices into [x; u], strictly increasing)
//                 | {"kind": "constant", "file": F}                tensor b (n)
//    "metric":      {"kind": "constant", "file": F}                tensor W (n x n)
//                 | {"kind": "cholesky_network", "diag": F, "offdiag": F2,
//                    "input_indices": [...], "w_lb": x}
//                 | {"kind": "planar_rotation", "file": F,           tensor P (n x n)
//                    "position_indices": [i, j], "angle_index": k}  (models/planar_metric.h)
//                 | {"kind": "flat", "file": F}      tensor P (n x n): M = Dz^T P Dz on the
//                                     dynamics' flat outputs (models/flat_outputs.h)
//    "controller":  {"kind": "min_norm"}                          the paper's CCM feedback
//                 | {"kind": "linear_gain", "file": F,             tensor K (nu x nx): K_b
//                    "position_indices": [...]}   (models/gain.h; docs/tracking.md)
//                 | {"kind": "flat_gain", "file": F,               tensor K (nu x nx) on z - z*
//                    "position_indices": [...], "control_period_s": T,  (models/flat_outputs.h;
//                    "nominal_input_abs": [nu]}    needs a flat metric)
//    "lambda": 0.3277,
//    "files": {"<name>": "<sha256 hex>", ...},   every component file, and nothing else
//    "provenance": {...},                          free-form (training data digests, seeds, ...)
//    "domain": {"x": REGION, "u": REGION}}         optional: the trusted domain D the bundle is
//                                                  to be certified on (src/domain/domain.h JSON)
// safed-model/1 (no controller) and safed-model/2 (a system name, no description) are
// refused with the command that regenerates them (`safed train`; `safed model describe`).
// Loading checks the format, every digest, every dimension and the orthogonality structure,
// and refuses a bundle that does not match with an InputError naming the file and the reason.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "models/components.h"
#include "models/flat_outputs.h"
#include "models/gain.h"
#include "system/description.h"

namespace safed {

inline constexpr const char* kModelFormat = "safed-model/3";

struct ModelBundle {
  std::string dir;
  std::string system;  // description.name
  SystemDescription description;
  int nx = 0;
  int nu = 0;
  std::unique_ptr<Dynamics> dynamics;
  std::unique_ptr<DisturbanceBound> disturbance;
  std::unique_ptr<Metric> metric;
  // The bounded-gain controller (model.json "controller": {"kind": "linear_gain", ...}), or
  // null for the paper's min-norm controller ({"kind": "min_norm"}, or no "controller").
  std::unique_ptr<LinearFeedbackGain> gain;
  // The flat-gain controller ("kind": "flat_gain"), and the flat metric it needs (*metric when
  // its kind is "flat", else null).
  std::unique_ptr<FlatFeedbackGain> flat_gain;
  const FlatMetric* flat_metric = nullptr;
  // With a gain or a flat gain: the state coordinates of the robot's position (the tube's position
  // projection, which the planners test against obstacles).
  std::vector<int> position_indices;
  double lambda = 0.0;                             // contraction rate (1/s)
  std::map<std::string, std::string> file_sha256;  // component files, as listed and verified
  std::string manifest_sha256;                     // of model.json itself
  nlohmann::json provenance;
  nlohmann::json domain;  // null when the bundle names no trusted domain
  // True when the metric is constant, or when it depends only on unactuated states and
  // g = [0; G2] (its first nx - nu rows zero): then the orthogonality condition holds exactly.
  bool orthogonality_by_construction = false;
};

// Which controller the bundle's constants are for ("controller" in model.json).
enum class ControllerKind { kMinNorm, kLinearGain, kFlatGain };
ControllerKind ControllerKindOf(const ModelBundle& model);
const char* ControllerKindName(ControllerKind kind);  // "min_norm", "linear_gain", "flat_gain"

// model.json's bytes as JSON (no checks of its members); throws InputError naming `path`.
nlohmann::json ParseBundleManifest(const std::string& bytes, const std::string& path);

// Loads and verifies DIR/model.json and its files.
ModelBundle LoadModelBundle(const std::string& dir);

// Writes the component files and model.json (last) into `dir` (which must exist). Throws
// InputError for a component kind that cannot be stored or an unwritable folder.
// The controller to record: the bounded-gain one (a gain, whose K_b is written as tensor K)
// with the position indices its tube projects onto, or (gain null) the min-norm one.
struct BundleController {
  const LinearFeedbackGain* gain = nullptr;
  const FlatFeedbackGain* flat_gain = nullptr;  // written as kind flat_gain (tensor K)
  std::vector<int> position_indices;
};
void WriteModelBundle(const std::string& dir, const SystemDescription& system,
                      const Dynamics& dynamics, const DisturbanceBound& disturbance,
                      const Metric& metric, double lambda,
                      const nlohmann::json& provenance = nlohmann::json::object(),
                      DType dtype = DType::kF64, const nlohmann::json& domain = nullptr,
                      const BundleController& controller = {});

// Rewrites DIR/model.json (format safed-model/2 or /3) as safed-model/3 with `system` as its
// description (its name may differ from the one the bundle had: a copy describes your robot),
// keeping every other member; the component files are unchanged. Throws InputError when the
// description is invalid or its sizes differ from the bundle's, and restores the old
// model.json when the result does not load. model.json's digest changes: certificates of the
// bundle no longer match it (certify again).
ModelBundle DescribeModelBundle(const std::string& dir, const SystemDescription& system);

// Matrices as safetensors tensors (row-major) and back; the reader checks the shape.
Tensor MatrixTensor(const Eigen::MatrixXd& m, DType dtype);
Eigen::MatrixXd TensorMatrix(const SafetensorsFile& file, const std::string& name,
                             std::int64_t rows, std::int64_t cols, const std::string& source);

}  // namespace safed

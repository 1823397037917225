#include "models/bundle.h"

#include "models/planar_metric.h"
#include "models/thrust_vector.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>

#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "common/strict_parse.h"

namespace safed {
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Parsing context: the bundle folder, its verified files, and which were used.
struct Loader {
  std::string dir;
  std::string manifest_path;
  std::map<std::string, std::string> files;  // name -> bytes (digest verified)
  std::map<std::string, bool> used;

  const nlohmann::json& Field(const nlohmann::json& obj, const std::string& key,
                              const std::string& context) const {
    if (!obj.is_object() || !obj.contains(key)) {
      throw InputError("missing field '" + key + "' in " + context, manifest_path);
    }
    return obj[key];
  }
  std::string String(const nlohmann::json& obj, const std::string& key,
                     const std::string& context) const {
    const auto& v = Field(obj, key, context);
    if (!v.is_string())
      throw InputError("field '" + key + "' in " + context + " is not a string", manifest_path);
    return v.get<std::string>();
  }
  SafetensorsFile Tensors(const nlohmann::json& obj, const std::string& key,
                          const std::string& context) {
    const std::string name = String(obj, key, context);
    const auto it = files.find(name);
    if (it == files.end()) {
      throw InputError(context + " names file '" + name + "' that is not listed in 'files'",
                       manifest_path);
    }
    used[name] = true;
    return ParseSafetensors(it->second, dir + "/" + name);
  }
  std::string PathOf(const nlohmann::json& obj, const std::string& key,
                     const std::string& context) const {
    return dir + "/" + String(obj, key, context);
  }
};

bool SafeFileName(const std::string& name) {
  return !name.empty() && name.find('/') == std::string::npos && name[0] != '.' &&
         name != "model.json" && name.find('\0') == std::string::npos;
}

std::unique_ptr<Dynamics> LoadDynamics(Loader& ld, const nlohmann::json& spec, int nx, int nu) {
  const std::string kind = ld.String(spec, "kind", "dynamics");
  if (kind == "linear") {
    const SafetensorsFile t = ld.Tensors(spec, "file", "dynamics");
    const std::string src = ld.PathOf(spec, "file", "dynamics");
    return std::make_unique<LinearDynamics>(TensorMatrix(t, "A", nx, nx, src),
                                            TensorMatrix(t, "B", nx, nu, src),
                                            TensorMatrix(t, "c", nx, 1, src));
  }
  if (kind == "known_nominal") {
    return std::make_unique<Quad10dNominalDynamics>();
  }
  if (kind == "thrust_vector") {
    const auto& g = ld.Field(spec, "gravity_mps2", "dynamics");
    if (!g.is_number())
      throw InputError("dynamics.gravity_mps2 must be a number", ld.manifest_path);
    const SafetensorsFile t = ld.Tensors(spec, "file", "dynamics");
    const std::string src = ld.PathOf(spec, "file", "dynamics");
    if (nx != 6 || nu != 3) {
      throw InputError("thrust_vector dynamics have 6 states and 3 inputs, the bundle " +
                           std::to_string(nx) + " and " + std::to_string(nu),
                       ld.manifest_path);
    }
    try {
      return std::make_unique<ThrustVectorDynamics>(
          TensorMatrix(t, "A_v", 3, 6, src), TensorMatrix(t, "c", 3, 1, src), g.get<double>());
    } catch (const InputError& e) {
      throw InputError(e.problem(), src);
    }
  }
  if (kind == "network_f_constant_g") {
    Mlp f =
        Mlp::FromSafetensors(ld.Tensors(spec, "f", "dynamics"), ld.PathOf(spec, "f", "dynamics"));
    const SafetensorsFile g = ld.Tensors(spec, "g", "dynamics");
    return std::make_unique<NetworkConstantGDynamics>(
        std::move(f), TensorMatrix(g, "g", nx, nu, ld.PathOf(spec, "g", "dynamics")));
  }
  if (kind == "network_f_network_g") {
    Mlp f =
        Mlp::FromSafetensors(ld.Tensors(spec, "f", "dynamics"), ld.PathOf(spec, "f", "dynamics"));
    Mlp g =
        Mlp::FromSafetensors(ld.Tensors(spec, "g", "dynamics"), ld.PathOf(spec, "g", "dynamics"));
    return std::make_unique<NetworkDynamics>(std::move(f), std::move(g), nu);
  }
  throw InputError("unknown dynamics kind '" + kind +
                       "' (known: linear, known_nominal, thrust_vector, network_f_constant_g, "
                       "network_f_network_g)",
                   ld.manifest_path);
}

// The optional "inputs" of a network disturbance bound: indices into [x; u], a non-empty
// strictly increasing array of integers in [0, nx + nu) (absent: all of [x; u]).
std::vector<int> LoadDisturbanceInputs(const Loader& ld, const nlohmann::json& spec, int nx,
                                       int nu) {
  if (!spec.contains("inputs")) return {};
  const nlohmann::json& inputs = spec["inputs"];
  const std::string rule =
      "disturbance inputs must be a non-empty array of strictly increasing "
      "integers in [0, nx + nu = " +
      std::to_string(nx + nu) + ")";
  if (!inputs.is_array() || inputs.empty()) {
    throw InputError(rule + ", got " + inputs.dump(), ld.manifest_path);
  }
  std::vector<int> indices;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const nlohmann::json& v = inputs[i];
    if (!v.is_number_integer() || v.get<std::int64_t>() < 0 || v.get<std::int64_t>() >= nx + nu ||
        (i > 0 && v.get<std::int64_t>() <= indices.back())) {
      throw InputError(rule + ", got " + v.dump() + " at position " + std::to_string(i),
                       ld.manifest_path);
    }
    indices.push_back(v.get<int>());
  }
  return indices;
}

std::unique_ptr<DisturbanceBound> LoadDisturbance(Loader& ld, const nlohmann::json& spec, int nx,
                                                  int nu) {
  const std::string kind = ld.String(spec, "kind", "disturbance");
  if (kind != "network" && spec.contains("inputs")) {
    throw InputError("disturbance inputs are for kind 'network' only, the kind is '" + kind + "'",
                     ld.manifest_path);
  }
  if (kind == "network") {
    std::vector<int> inputs = LoadDisturbanceInputs(ld, spec, nx, nu);
    const std::string src = ld.PathOf(spec, "file", "disturbance");
    Mlp net = Mlp::FromSafetensors(ld.Tensors(spec, "file", "disturbance"), src);
    if (!inputs.empty() && net.input_dim() != static_cast<int>(inputs.size())) {
      throw InputError("disturbance inputs select " + std::to_string(inputs.size()) +
                           " coordinates of [x; u], the network " + src + " takes " +
                           std::to_string(net.input_dim()),
                       ld.manifest_path);
    }
    return std::make_unique<NetworkDisturbanceBound>(std::move(net), nx, nu, std::move(inputs));
  }
  if (kind == "constant") {
    const SafetensorsFile t = ld.Tensors(spec, "file", "disturbance");
    return std::make_unique<ConstantDisturbanceBound>(
        TensorMatrix(t, "b", nx, 1, ld.PathOf(spec, "file", "disturbance")), nu);
  }
  throw InputError("unknown disturbance kind '" + kind + "' (known: network, constant)",
                   ld.manifest_path);
}

std::unique_ptr<Metric> LoadMetric(Loader& ld, const nlohmann::json& spec, int nx,
                                   const Dynamics& dynamics) {
  const std::string kind = ld.String(spec, "kind", "metric");
  if (kind == "flat") {
    if (!dynamics.flat_outputs()) {
      throw InputError(
          "a flat metric needs dynamics with flat outputs (known_nominal, thrust_vector), not '" +
              dynamics.kind() + "'",
          ld.manifest_path);
    }
    const SafetensorsFile t = ld.Tensors(spec, "file", "metric");
    return std::make_unique<FlatMetric>(
        TensorMatrix(t, "P", nx, nx, ld.PathOf(spec, "file", "metric")), *dynamics.flat_outputs());
  }
  if (kind == "constant") {
    const SafetensorsFile t = ld.Tensors(spec, "file", "metric");
    return std::make_unique<ConstantMetric>(
        TensorMatrix(t, "W", nx, nx, ld.PathOf(spec, "file", "metric")));
  }
  if (kind == "cholesky_network") {
    Mlp diag =
        Mlp::FromSafetensors(ld.Tensors(spec, "diag", "metric"), ld.PathOf(spec, "diag", "metric"));
    Mlp off = Mlp::FromSafetensors(ld.Tensors(spec, "offdiag", "metric"),
                                   ld.PathOf(spec, "offdiag", "metric"));
    const auto& idx = ld.Field(spec, "input_indices", "metric");
    const auto& wlb = ld.Field(spec, "w_lb", "metric");
    if (!idx.is_array() || !wlb.is_number()) {
      throw InputError("metric input_indices must be an array and w_lb a number", ld.manifest_path);
    }
    std::vector<int> indices;
    for (const auto& i : idx) {
      if (!i.is_number_integer())
        throw InputError("metric input_indices must be integers", ld.manifest_path);
      indices.push_back(i.get<int>());
    }
    return std::make_unique<CholeskyNetworkMetric>(std::move(diag), std::move(off),
                                                   std::move(indices), nx, wlb.get<double>());
  }
  if (kind == "planar_rotation") {
    const SafetensorsFile t = ld.Tensors(spec, "file", "metric");
    const auto& pos = ld.Field(spec, "position_indices", "metric");
    const auto& ang = ld.Field(spec, "angle_index", "metric");
    if (!pos.is_array() || pos.size() != 2 || !pos[0].is_number_integer() ||
        !pos[1].is_number_integer() || !ang.is_number_integer()) {
      throw InputError("metric position_indices must be two integers and angle_index an integer",
                       ld.manifest_path);
    }
    return std::make_unique<PlanarRotationMetric>(
        TensorMatrix(t, "P", nx, nx, ld.PathOf(spec, "file", "metric")), pos[0].get<int>(),
        pos[1].get<int>(), ang.get<int>());
  }
  throw InputError("unknown metric kind '" + kind +
                       "' (known: constant, cholesky_network, planar_rotation, flat)",
                   ld.manifest_path);
}

// The controller's "position_indices": distinct state indices, at least one.
std::vector<int> LoadPositionIndices(const Loader& ld, const nlohmann::json& spec, int nx) {
  const auto& pos = ld.Field(spec, "position_indices", "controller");
  if (!pos.is_array() || pos.empty()) {
    throw InputError("controller.position_indices must be a non-empty array", ld.manifest_path);
  }
  std::vector<int> indices;
  for (const auto& i : pos) {
    if (!i.is_number_integer() || i.get<std::int64_t>() < 0 || i.get<std::int64_t>() >= nx ||
        std::count(indices.begin(), indices.end(), i.get<int>()) > 0) {
      throw InputError("controller.position_indices: " + i.dump() +
                           " is not a new state index below nx = " + std::to_string(nx),
                       ld.manifest_path);
    }
    indices.push_back(i.get<int>());
  }
  return indices;
}

// The flat gain's "control_period_s" (> 0) and "nominal_input_abs" (nu values >= 0).
FlatSampling LoadSampling(const Loader& ld, const nlohmann::json& spec, int nu) {
  const auto& period = ld.Field(spec, "control_period_s", "controller");
  const auto& nominal = ld.Field(spec, "nominal_input_abs", "controller");
  if (!period.is_number() || !(period.get<double>() > 0)) {
    throw InputError("controller.control_period_s must be a number > 0, got " + period.dump(),
                     ld.manifest_path);
  }
  if (!nominal.is_array() || static_cast<int>(nominal.size()) != nu) {
    throw InputError(
        "controller.nominal_input_abs must list nu = " + std::to_string(nu) + " numbers",
        ld.manifest_path);
  }
  FlatSampling s;
  s.control_period_s = period.get<double>();
  s.nominal_input_abs.resize(nu);
  for (int i = 0; i < nu; ++i) {
    if (!nominal[i].is_number())
      throw InputError("controller.nominal_input_abs must list numbers", ld.manifest_path);
    s.nominal_input_abs[i] = nominal[i].get<double>();
  }
  return s;
}

// "controller": {"kind": "min_norm"} | {"kind": "linear_gain" | "flat_gain", "file": F
// (tensor K, nu x nx), "position_indices": [...]}. After the dynamics and the metric (the
// linear gain's frame is the metric's, its contraction argument needs a constant g; the flat
// gain needs the flat metric).
void LoadController(Loader& ld, const nlohmann::json& spec, ModelBundle* b) {
  const std::string kind = ld.String(spec, "kind", "controller");
  if (!b->dynamics->control_affine() && kind != "flat_gain") {
    throw InputError("dynamics of kind '" + b->dynamics->kind() +
                         "' are not control-affine: "
                         "their controller must be flat_gain, not " +
                         kind,
                     ld.manifest_path);
  }
  if (kind == "min_norm") {
    if (spec.size() != 1)
      throw InputError("a min_norm controller has no other fields", ld.manifest_path);
    return;
  }
  if (kind != "linear_gain" && kind != "flat_gain") {
    throw InputError(
        "unknown controller kind '" + kind + "' (known: min_norm, linear_gain, flat_gain)",
        ld.manifest_path);
  }
  for (auto it = spec.begin(); it != spec.end(); ++it) {
    const bool sampling =
        kind == "flat_gain" && (it.key() == "control_period_s" || it.key() == "nominal_input_abs");
    if (it.key() != "kind" && it.key() != "file" && it.key() != "position_indices" && !sampling) {
      throw InputError("unknown field 'controller." + it.key() + "'", ld.manifest_path);
    }
  }
  if (kind == "linear_gain" && !b->dynamics->g_is_constant()) {
    throw InputError("a linear_gain controller needs dynamics with a constant g", ld.manifest_path);
  }
  if (kind == "flat_gain" && !b->flat_metric) {
    throw InputError("a flat_gain controller needs a flat metric", ld.manifest_path);
  }
  const SafetensorsFile t = ld.Tensors(spec, "file", "controller");
  const Eigen::MatrixXd k =
      TensorMatrix(t, "K", b->nu, b->nx, ld.PathOf(spec, "file", "controller"));
  try {
    if (kind == "linear_gain") {
      b->gain = std::make_unique<LinearFeedbackGain>(k, *b->metric);
    } else {
      b->flat_gain = std::make_unique<FlatFeedbackGain>(k, b->flat_metric->outputs(),
                                                        LoadSampling(ld, spec, b->nu));
    }
  } catch (const InputError& e) {
    throw InputError(e.problem(), ld.manifest_path + ": controller");
  }
  b->position_indices = LoadPositionIndices(ld, spec, b->nx);
}

// Refuses a model.json that is not an object or has a member it does not know.
void CheckManifestKeys(const Loader& ld, const nlohmann::json& j) {
  if (!j.is_object()) throw InputError("model.json is not an object", ld.manifest_path);
  static const char* kKeys[] = {"format",   "system",      "nx",     "nu",
                                "dynamics", "disturbance", "metric", "lambda",
                                "files",    "provenance",  "domain", "controller"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find(std::begin(kKeys), std::end(kKeys), it.key()) == std::end(kKeys)) {
      throw InputError("unknown field '" + it.key() + "'", ld.manifest_path);
    }
  }
}

// Refuses a model.json whose format is not kModelFormat, saying how to regenerate an old one.
void CheckManifestFormat(const Loader& ld, const nlohmann::json& j) {
  const std::string format = ld.String(j, "format", "model.json");
  if (format != kModelFormat) {
    const char* why = format == "safed-model/1"
                          ? " (safed-model/1 named no controller; regenerate the bundle with "
                            "`safed train`)"
                      : format == "safed-model/2"
                          ? " (safed-model/2 named its system without describing it; add the "
                            "description with `safed model describe --model DIR`, or "
                            "`--system-file FILE` for a system of your own)"
                          : "";
    throw InputError("format '" + format + "' is not '" + kModelFormat + "'" + why,
                     ld.manifest_path);
  }
}

// Reads the system description, nx, nu, lambda, provenance and domain of model.json into `b`.
void LoadManifestHeader(const Loader& ld, const nlohmann::json& j, ModelBundle* b) {
  b->description =
      SystemDescriptionFromJson(ld.Field(j, "system", "model.json"), ld.manifest_path, "system");
  b->system = b->description.name;
  const auto& nx = ld.Field(j, "nx", "model.json");
  const auto& nu = ld.Field(j, "nu", "model.json");
  if (!nx.is_number_unsigned() || !nu.is_number_unsigned() || nx.get<int>() < 1 ||
      nu.get<int>() < 1 || nu.get<int>() > nx.get<int>()) {
    throw InputError("nx and nu must be integers with 1 <= nu <= nx", ld.manifest_path);
  }
  b->nx = nx.get<int>();
  b->nu = nu.get<int>();
  if (b->description.state_dim() != b->nx || b->description.input_dim() != b->nu) {
    throw InputError("the system description has " + std::to_string(b->description.state_dim()) +
                         " states and " + std::to_string(b->description.input_dim()) +
                         " inputs, the bundle declares nx = " + std::to_string(b->nx) +
                         ", nu = " + std::to_string(b->nu),
                     ld.manifest_path + ": field 'system'");
  }
  const auto& lambda = ld.Field(j, "lambda", "model.json");
  if (!lambda.is_number() || !(lambda.get<double>() > 0) || !std::isfinite(lambda.get<double>())) {
    throw InputError("lambda must be a positive number, got " + lambda.dump(), ld.manifest_path);
  }
  b->lambda = lambda.get<double>();
  b->provenance = j.value("provenance", nlohmann::json::object());
  b->domain = j.value("domain", nlohmann::json());
  if (!b->domain.is_null() && (!b->domain.is_object() || !b->domain.contains("x") ||
                               !b->domain.contains("u") || b->domain.size() != 2)) {
    throw InputError("'domain' must be {\"x\": region, \"u\": region}", ld.manifest_path);
  }
}

// Reads every file model.json lists, checks its digest, and keeps its bytes in `ld`.
void LoadManifestFiles(Loader& ld, const nlohmann::json& j, ModelBundle* b) {
  const auto& files = ld.Field(j, "files", "model.json");
  if (!files.is_object()) throw InputError("'files' must be an object", ld.manifest_path);
  for (auto it = files.begin(); it != files.end(); ++it) {
    const std::string& name = it.key();
    if (!SafeFileName(name)) {
      throw InputError("file name '" + name + "' must be a plain name inside the bundle",
                       ld.manifest_path);
    }
    if (!it.value().is_string()) {
      throw InputError("digest of '" + name + "' is not a string", ld.manifest_path);
    }
    const std::string path = ld.dir + "/" + name;
    std::string bytes = ReadFileBytes(path);
    const std::string digest = Sha256Hex(bytes);
    if (digest != it.value().get<std::string>()) {
      throw InputError("sha256 mismatch: file has " + digest + ", model.json lists " +
                           it.value().get<std::string>(),
                       path);
    }
    b->file_sha256[name] = digest;
    ld.files[name] = std::move(bytes);
  }
}

// Loads the dynamics, disturbance bound, metric and controller; refuses a file none of them uses.
void LoadComponents(Loader& ld, const nlohmann::json& j, ModelBundle* b) {
  b->dynamics = LoadDynamics(ld, ld.Field(j, "dynamics", "model.json"), b->nx, b->nu);
  b->disturbance = LoadDisturbance(ld, ld.Field(j, "disturbance", "model.json"), b->nx, b->nu);
  b->metric = LoadMetric(ld, ld.Field(j, "metric", "model.json"), b->nx, *b->dynamics);
  b->flat_metric = b->metric->as_flat();
  LoadController(ld, ld.Field(j, "controller", "model.json"), b);
  if (!b->position_indices.empty() && !b->description.position_indices.empty() &&
      b->position_indices != b->description.position_indices) {
    throw InputError("the controller's position_indices " +
                         nlohmann::json(b->position_indices).dump() +
                         " differ from the system description's " +
                         nlohmann::json(b->description.position_indices).dump(),
                     ld.manifest_path);
  }
  for (const auto& [name, digest] : b->file_sha256) {
    if (!ld.used[name]) {
      throw InputError("file '" + name + "' is listed but no component uses it", ld.manifest_path);
    }
  }
}

// Refuses components whose dimensions differ from the bundle's nx and nu.
void CheckComponentDims(const Loader& ld, const ModelBundle& b) {
  auto dims_error = [&](const std::string& what, int n, int m) {
    throw InputError(
        what + " has dimensions n = " + std::to_string(n) + ", m = " + std::to_string(m) +
            ", the bundle declares nx = " + std::to_string(b.nx) + ", nu = " + std::to_string(b.nu),
        ld.manifest_path);
  };
  if (b.dynamics->state_dim() != b.nx || b.dynamics->input_dim() != b.nu) {
    dims_error("dynamics", b.dynamics->state_dim(), b.dynamics->input_dim());
  }
  if (b.disturbance->state_dim() != b.nx || b.disturbance->input_dim() != b.nu) {
    dims_error("disturbance bound", b.disturbance->state_dim(), b.disturbance->input_dim());
  }
  if (b.metric->dim() != b.nx) dims_error("metric", b.metric->dim(), b.nx);
}

// Sets b->orthogonality_by_construction, refusing a metric and g for which it would not hold.
void SetOrthogonality(const Loader& ld, ModelBundle* b) {
  // Orthogonality by construction (docs/method.md, "Departures").
  if (b->metric->is_constant()) {
    b->orthogonality_by_construction = true;
  } else if (b->flat_metric) {
    // Dz is the identity on the unactuated outputs (FlatOutputs' contract), so W's unactuated
    // block is P^-1's: constant, and g = [0; I] keeps the orthogonality condition exact.
    b->orthogonality_by_construction = true;
  } else {
    const int unactuated = b->nx - b->nu;
    if (!b->dynamics->g_is_constant()) {
      throw InputError(
          "a state-dependent metric needs a constant g = [0; G2] for the "
          "orthogonality condition to hold by construction",
          ld.manifest_path);
    }
    const Eigen::MatrixXd g = b->dynamics->G(Eigen::VectorXd::Zero(b->nx));
    if (unactuated > 0 && g.topRows(unactuated).cwiseAbs().maxCoeff() != 0.0) {
      throw InputError("g's first nx - nu = " + std::to_string(unactuated) +
                           " rows must be zero (g = [0; G2]) for a state-dependent metric",
                       ld.manifest_path);
    }
    for (int i : b->metric->input_indices()) {
      if (i >= unactuated) {
        throw InputError("metric depends on state " + std::to_string(i) +
                             ", an actuated state (indices >= " + std::to_string(unactuated) +
                             "); the orthogonality condition would not hold by construction",
                         ld.manifest_path);
      }
    }
    b->orthogonality_by_construction = true;
  }
}

// Writes a bundle's component files into `dir` (as `dtype`) and lists their digests in `files`.
struct ComponentWriter {
  const std::string& dir;
  DType dtype;
  nlohmann::json files;

  // Writes `file` as DIR/name, lists its digest, and returns `name`.
  std::string Write(const std::string& name, const SafetensorsFile& file) {
    const std::string bytes = SerializeSafetensors(file);
    WriteFileAtomic(dir + "/" + name, bytes);
    files[name] = Sha256Hex(bytes);
    return name;
  }
  // A file holding the named matrices `ms` as tensors of `dtype`.
  SafetensorsFile Matrices(
      std::initializer_list<std::pair<const char*, Eigen::MatrixXd>> ms) const {
    SafetensorsFile f;
    for (const auto& [name, m] : ms) f.tensors[name] = MatrixTensor(m, dtype);
    return f;
  }
};

// Writes the dynamics' files and sets j["dynamics"], for each kind of dynamics.
class DynamicsStore final : public DynamicsVisitor {
 public:
  DynamicsStore(ComponentWriter* writer, nlohmann::json* j) : writer_(writer), j_(j) {}
  void Visit(const LinearDynamics& d) override {
    (*j_)["dynamics"] = {
        {"kind", "linear"},
        {"file", writer_->Write("dynamics.safetensors",
                                writer_->Matrices({{"A", d.a()}, {"B", d.b()}, {"c", d.c()}}))}};
  }
  void Visit(const Quad10dNominalDynamics&) override {
    (*j_)["dynamics"] = {{"kind", "known_nominal"}};
  }
  void Visit(const ThrustVectorDynamics& d) override {
    (*j_)["dynamics"] = {
        {"kind", "thrust_vector"},
        {"gravity_mps2", d.gravity_mps2()},
        {"file", writer_->Write("dynamics.safetensors",
                                writer_->Matrices({{"A_v", d.a_v()}, {"c", d.c_v()}}))}};
  }
  void Visit(const NetworkConstantGDynamics& d) override {
    (*j_)["dynamics"] = {
        {"kind", "network_f_constant_g"},
        {"f", writer_->Write("f.safetensors", d.f().ToSafetensors(writer_->dtype))},
        {"g", writer_->Write("g.safetensors", writer_->Matrices({{"g", d.g()}}))}};
  }
  void Visit(const NetworkDynamics& d) override {
    (*j_)["dynamics"] = {
        {"kind", "network_f_network_g"},
        {"f", writer_->Write("f.safetensors", d.f().ToSafetensors(writer_->dtype))},
        {"g", writer_->Write("g.safetensors", d.g().ToSafetensors(writer_->dtype))}};
  }
  void VisitOther(const Dynamics& d) override {
    throw InputError("cannot store dynamics of kind '" + d.kind() + "'", writer_->dir);
  }

 private:
  ComponentWriter* writer_;
  nlohmann::json* j_;
};

// Writes the disturbance bound's file and sets j["disturbance"], for each kind of bound.
class DisturbanceStore final : public DisturbanceVisitor {
 public:
  DisturbanceStore(ComponentWriter* writer, nlohmann::json* j) : writer_(writer), j_(j) {}
  void Visit(const NetworkDisturbanceBound& w) override {
    (*j_)["disturbance"] = {
        {"kind", "network"},
        {"file", writer_->Write("w.safetensors", w.net().ToSafetensors(writer_->dtype))}};
    if (!w.selected_inputs().empty()) (*j_)["disturbance"]["inputs"] = w.selected_inputs();
  }
  void Visit(const ConstantDisturbanceBound& w) override {
    (*j_)["disturbance"] = {
        {"kind", "constant"},
        {"file", writer_->Write("w.safetensors", writer_->Matrices({{"b", w.b()}}))}};
  }
  void VisitOther(const DisturbanceBound& w) override {
    throw InputError("cannot store a disturbance bound of kind '" + w.kind() + "'", writer_->dir);
  }

 private:
  ComponentWriter* writer_;
  nlohmann::json* j_;
};

// Writes the metric's files and sets j["metric"], for each kind of metric. Any constant
// metric is stored as its one matrix W.
class MetricStore final : public MetricVisitor {
 public:
  MetricStore(ComponentWriter* writer, nlohmann::json* j) : writer_(writer), j_(j) {}
  void Visit(const ConstantMetric& m) override { StoreConstant(m); }
  void Visit(const CholeskyNetworkMetric& m) override {
    (*j_)["metric"] = {
        {"kind", "cholesky_network"},
        {"diag", writer_->Write("W_diag.safetensors", m.diag().ToSafetensors(writer_->dtype))},
        {"offdiag",
         writer_->Write("W_offdiag.safetensors", m.offdiag().ToSafetensors(writer_->dtype))},
        {"input_indices", m.input_indices()},
        {"w_lb", m.w_lb()}};
  }
  void Visit(const FlatMetric& m) override {
    (*j_)["metric"] = {
        {"kind", "flat"},
        {"file", writer_->Write("metric.safetensors", writer_->Matrices({{"P", m.p()}}))}};
  }
  void Visit(const PlanarRotationMetric& m) override {
    (*j_)["metric"] = {
        {"kind", "planar_rotation"},
        {"file", writer_->Write("metric.safetensors", writer_->Matrices({{"P", m.p()}}))},
        {"position_indices", {m.px_index(), m.py_index()}},
        {"angle_index", m.angle_index()}};
  }
  void VisitOther(const Metric& m) override {
    if (!m.is_constant()) {
      throw InputError("cannot store a metric of kind '" + m.kind() + "'", writer_->dir);
    }
    StoreConstant(m);
  }

 private:
  void StoreConstant(const Metric& m) {
    (*j_)["metric"] = {
        {"kind", "constant"},
        {"file", writer_->Write("metric.safetensors",
                                writer_->Matrices({{"W", m.W(Eigen::VectorXd::Zero(m.dim()))}}))}};
  }
  ComponentWriter* writer_;
  nlohmann::json* j_;
};

// Writes the controller's gain file (if any) and sets j["controller"].
void StoreController(const BundleController& controller, const Dynamics& dynamics,
                     ComponentWriter* writer, nlohmann::json* j) {
  if (controller.gain) {
    (*j)["controller"] = {
        {"kind", "linear_gain"},
        {"file",
         writer->Write("gain.safetensors", writer->Matrices({{"K", controller.gain->k_body()}}))},
        {"position_indices", controller.position_indices}};
  } else if (controller.flat_gain) {
    const FlatSampling& fs = controller.flat_gain->sampling();
    if (!(fs.control_period_s > 0) || fs.nominal_input_abs.size() != dynamics.input_dim()) {
      throw InputError("a flat gain is stored with its control period and nominal input bound",
                       writer->dir);
    }
    (*j)["controller"] = {
        {"kind", "flat_gain"},
        {"file",
         writer->Write("gain.safetensors", writer->Matrices({{"K", controller.flat_gain->k()}}))},
        {"position_indices", controller.position_indices},
        {"control_period_s", fs.control_period_s},
        {"nominal_input_abs",
         std::vector<double>(fs.nominal_input_abs.data(),
                             fs.nominal_input_abs.data() + fs.nominal_input_abs.size())}};
  } else {
    (*j)["controller"] = {{"kind", "min_norm"}};
  }
}

}  // namespace

ControllerKind ControllerKindOf(const ModelBundle& model) {
  if (model.flat_gain) return ControllerKind::kFlatGain;
  return model.gain ? ControllerKind::kLinearGain : ControllerKind::kMinNorm;
}

const char* ControllerKindName(ControllerKind kind) {
  switch (kind) {
    case ControllerKind::kMinNorm:
      return "min_norm";
    case ControllerKind::kLinearGain:
      return "linear_gain";
    case ControllerKind::kFlatGain:
      return "flat_gain";
  }
  SAFED_CHECK(false, "controller kind");
}

Tensor MatrixTensor(const Eigen::MatrixXd& m, DType dtype) {
  Tensor t;
  t.dtype = dtype;
  t.shape = m.cols() == 1 ? std::vector<std::int64_t>{m.rows()}
                          : std::vector<std::int64_t>{m.rows(), m.cols()};
  const RowMajor rm = m;
  t.values.assign(rm.data(), rm.data() + rm.size());
  return t;
}

Eigen::MatrixXd TensorMatrix(const SafetensorsFile& file, const std::string& name,
                             std::int64_t rows, std::int64_t cols, const std::string& source) {
  const auto it = file.tensors.find(name);
  if (it == file.tensors.end()) throw InputError("missing tensor '" + name + "'", source);
  const std::vector<std::int64_t> expected =
      cols == 1 ? std::vector<std::int64_t>{rows} : std::vector<std::int64_t>{rows, cols};
  if (it->second.shape != expected) {
    throw InputError("tensor '" + name + "' must have shape " + nlohmann::json(expected).dump() +
                         ", has " + nlohmann::json(it->second.shape).dump(),
                     source);
  }
  for (double v : it->second.values) {
    if (!std::isfinite(v)) throw InputError("non-finite value in tensor '" + name + "'", source);
  }
  return Eigen::Map<const RowMajor>(it->second.values.data(), rows, cols);
}

nlohmann::json ParseBundleManifest(const std::string& bytes, const std::string& path) {
  StrictJsonResult parsed = ParseStrictJson(bytes);
  if (!parsed.ok()) {
    throw InputError(std::string("not valid JSON (") + parsed.message + ")", path);
  }
  return std::move(parsed.value);
}

ModelBundle LoadModelBundle(const std::string& dir) {
  Loader ld;
  ld.dir = dir;
  ld.manifest_path = dir + "/model.json";
  const std::string manifest_bytes = ReadFileBytes(ld.manifest_path);
  const nlohmann::json j = ParseBundleManifest(manifest_bytes, ld.manifest_path);
  CheckManifestKeys(ld, j);
  CheckManifestFormat(ld, j);
  ModelBundle b;
  b.dir = dir;
  b.manifest_sha256 = Sha256Hex(manifest_bytes);
  LoadManifestHeader(ld, j, &b);

  LoadManifestFiles(ld, j, &b);

  LoadComponents(ld, j, &b);

  CheckComponentDims(ld, b);

  SetOrthogonality(ld, &b);
  return b;
}

void WriteModelBundle(const std::string& dir, const SystemDescription& system,
                      const Dynamics& dynamics, const DisturbanceBound& disturbance,
                      const Metric& metric, double lambda, const nlohmann::json& provenance,
                      DType dtype, const nlohmann::json& domain,
                      const BundleController& controller) {
  nlohmann::json j;
  system.Validate(dir + "/model.json (the description)");
  if (system.state_dim() != dynamics.state_dim() || system.input_dim() != dynamics.input_dim()) {
    throw InputError("the description of '" + system.name + "' does not match the model's size",
                     dir + "/model.json");
  }
  j["format"] = kModelFormat;
  j["system"] = SystemDescriptionToJson(system);
  j["nx"] = dynamics.state_dim();
  j["nu"] = dynamics.input_dim();
  j["lambda"] = lambda;
  j["provenance"] = provenance;
  if (!domain.is_null()) j["domain"] = domain;
  ComponentWriter writer{dir, dtype, nlohmann::json::object()};

  DynamicsStore dynamics_store(&writer, &j);
  dynamics.Accept(dynamics_store);

  DisturbanceStore disturbance_store(&writer, &j);
  disturbance.Accept(disturbance_store);

  MetricStore metric_store(&writer, &j);
  metric.Accept(metric_store);
  StoreController(controller, dynamics, &writer, &j);
  j["files"] = writer.files;
  WriteFileAtomic(dir + "/model.json", j.dump(2) + "\n");
}

ModelBundle DescribeModelBundle(const std::string& dir, const SystemDescription& system) {
  const std::string path = dir + "/model.json";
  const std::string old_bytes = ReadFileBytes(path);
  nlohmann::json j = ParseBundleManifest(old_bytes, path);
  const nlohmann::json f = j.is_object() ? j.value("format", nlohmann::json()) : nlohmann::json();
  const std::string format = f.is_string() ? f.get<std::string>() : f.dump();
  if (format != "safed-model/2" && format != kModelFormat) {
    throw InputError("format '" + format + "' cannot be described (safed-model/2 or /3 only; " +
                         "regenerate older bundles with `safed train`)",
                     path);
  }
  system.Validate(path + " (the description)");
  const nlohmann::json nx = j.value("nx", nlohmann::json()), nu = j.value("nu", nlohmann::json());
  if (!nx.is_number_integer() || !nu.is_number_integer() || nx.get<int>() != system.state_dim() ||
      nu.get<int>() != system.input_dim()) {
    throw InputError("the description of '" + system.name + "' has " +
                         std::to_string(system.state_dim()) + " states and " +
                         std::to_string(system.input_dim()) +
                         " inputs, the bundle nx = " + nx.dump() + ", nu = " + nu.dump(),
                     path);
  }
  j["format"] = kModelFormat;
  j["system"] = SystemDescriptionToJson(system);
  WriteFileAtomic(path, j.dump(2) + "\n");
  try {
    return LoadModelBundle(dir);
  } catch (const InputError&) {
    WriteFileAtomic(path, old_bytes);  // a bundle that does not load keeps its old model.json
    throw;
  }
}

}  // namespace safed

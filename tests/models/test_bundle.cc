// Model bundles: round trips of every component kind, and refusal of tampered or
// inconsistent bundles naming the file and the reason.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/file_io.h"
#include "models/bundle.h"
#include "models/planar_metric.h"
#include "models/thrust_vector.h"
#include "tests/models/model_test_util.h"
#include "tests/system_test_util.h"

namespace safed {
namespace {

using testing::JackalG;
using testing::RandomMlp;
using testing::RandomVector;
using testing::WriteJackalLike;

std::string FreshDir(const std::string& name) { return testing::FreshDir("bundle_" + name); }

void ExpectRefused(const std::string& dir, const std::string& fragment) {
  try {
    LoadModelBundle(dir);
    FAIL() << "accepted; expected: " << fragment;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

void EditManifest(const std::string& dir, const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json j = nlohmann::json::parse(ReadFileBytes(dir + "/model.json"));
  edit(j);
  WriteFileAtomic(dir + "/model.json", j.dump(2));
}

TEST(Bundle, JackalLikeRoundTrip) {
  Rng rng(1);
  const std::string dir = FreshDir("jackal");
  WriteJackalLike(dir, rng);
  const ModelBundle b = LoadModelBundle(dir);
  EXPECT_EQ(b.system, "jackal");
  EXPECT_EQ(b.nx, 5);
  EXPECT_EQ(b.nu, 2);
  EXPECT_EQ(b.lambda, 0.3277);
  EXPECT_EQ(b.provenance["seed"], 7);
  EXPECT_TRUE(b.orthogonality_by_construction);
  EXPECT_EQ(b.file_sha256.size(), 5u);  // f, g, w, W_diag, W_offdiag
  // A second write of the loaded components gives identical files.
  const std::string dir2 = FreshDir("jackal2");
  safed::WriteModelBundle(dir2, b.description, *b.dynamics, *b.disturbance, *b.metric, b.lambda,
                          b.provenance);
  for (const auto& [name, digest] : b.file_sha256) {
    EXPECT_EQ(LoadModelBundle(dir2).file_sha256.at(name), digest) << name;
  }
  EXPECT_EQ(ReadFileBytes(dir + "/model.json"), ReadFileBytes(dir2 + "/model.json"));
}

TEST(Bundle, LinearAndConstantComponentsRoundTrip) {
  Rng rng(2);
  const std::string dir = FreshDir("linear");
  Eigen::MatrixXd a = Eigen::MatrixXd::NullaryExpr(6, 6, [&]() { return rng.Uniform(-1, 1); });
  Eigen::MatrixXd bm = Eigen::MatrixXd::NullaryExpr(6, 3, [&]() { return rng.Uniform(-1, 1); });
  const LinearDynamics dyn(a, bm, RandomVector(6, -1, 1, rng));
  const ConstantDisturbanceBound w(RandomVector(6, 0, 1, rng), 3);
  Eigen::MatrixXd wm = Eigen::MatrixXd::Identity(6, 6) * 2;
  wm(0, 1) = wm(1, 0) = 0.3;
  testing::WriteModelBundle(dir, "crazyflie", dyn, w, ConstantMetric(wm), 2.0);
  const ModelBundle b = LoadModelBundle(dir);
  const Eigen::VectorXd x = RandomVector(6, -1, 1, rng), u = RandomVector(3, -1, 1, rng);
  EXPECT_EQ(b.dynamics->Evaluate(x, u), dyn.Evaluate(x, u));
  EXPECT_EQ(b.disturbance->Evaluate(x, u), w.Evaluate(x, u));
  EXPECT_EQ(b.metric->W(x), wm);
  EXPECT_EQ(b.dynamics->kind(), "linear");
}

TEST(Bundle, NetworkFAndGRoundTrip) {
  Rng rng(8);
  const std::string dir = FreshDir("fg");
  const NetworkDynamics dyn(RandomMlp({4, 8, 4}, {Activation::kTanh, Activation::kIdentity}, rng),
                            RandomMlp({4, 8, 8}, {Activation::kTanh, Activation::kIdentity}, rng),
                            2);
  const NetworkDisturbanceBound w(
      RandomMlp({6, 8, 4}, {Activation::kReLU, Activation::kSoftplus}, rng), 4, 2);
  testing::WriteModelBundle(dir, "custom", dyn, w, ConstantMetric(Eigen::MatrixXd::Identity(4, 4)),
                            0.5);
  const ModelBundle b = LoadModelBundle(dir);
  EXPECT_EQ(b.dynamics->kind(), "network_f_network_g");
  EXPECT_FALSE(b.dynamics->g_is_constant());
  const Eigen::VectorXd x = RandomVector(4, -1, 1, rng), u = RandomVector(2, -1, 1, rng);
  EXPECT_EQ(b.dynamics->Evaluate(x, u), dyn.Evaluate(x, u));
  EXPECT_EQ(b.disturbance->Evaluate(x, u), w.Evaluate(x, u));
}

TEST(Bundle, KnownNominalNeedsNoFile) {
  Rng rng(3);
  const std::string dir = FreshDir("quad");
  const NetworkDisturbanceBound w(
      RandomMlp({14, 8, 10}, {Activation::kReLU, Activation::kSoftplus}, rng), 10, 4);
  testing::WriteModelBundle(dir, "quad10d", Quad10dNominalDynamics(), w,
                            ConstantMetric(Eigen::MatrixXd::Identity(10, 10)), 1.29);
  const ModelBundle b = LoadModelBundle(dir);
  EXPECT_EQ(b.dynamics->kind(), "known_nominal");
  EXPECT_EQ(b.file_sha256.size(), 2u);  // w, metric
}

TEST(Bundle, OneChangedByteIsRefused) {
  Rng rng(4);
  const std::string dir = FreshDir("tamper");
  WriteJackalLike(dir, rng);
  std::string bytes = ReadFileBytes(dir + "/w.safetensors");
  bytes[bytes.size() - 3] ^= 0x01;
  WriteFileAtomic(dir + "/w.safetensors", bytes);
  ExpectRefused(dir, "sha256 mismatch");
  ExpectRefused(dir, "w.safetensors");
}

TEST(Bundle, MissingAndUnlistedFiles) {
  Rng rng(5);
  std::string dir = FreshDir("missing");
  WriteJackalLike(dir, rng);
  std::remove((dir + "/f.safetensors").c_str());
  ExpectRefused(dir, "cannot read file");

  dir = FreshDir("unlisted");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["files"].erase("g.safetensors"); });
  ExpectRefused(dir, "names file 'g.safetensors' that is not listed");

  dir = FreshDir("unused");
  WriteJackalLike(dir, rng);
  WriteFileAtomic(dir + "/extra.bin", "x");
  EditManifest(dir, [](nlohmann::json& j) {
    j["files"]["extra.bin"] = "2d711642b726b04401627ca9fbac32f5c8530fb1903cc4db02258717921a4881";
  });
  ExpectRefused(dir, "listed but no component uses it");

  dir = FreshDir("traversal");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["files"]["../etc/passwd"] = "00"; });
  ExpectRefused(dir, "must be a plain name");
}

TEST(Bundle, InconsistentManifest) {
  Rng rng(6);
  std::string dir = FreshDir("dims");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["nx"] = 6; });
  ExpectRefused(dir,
                "the system description has 5 states and 2 inputs, the bundle declares nx = 6");
  // With the description grown too, the stored tensors disagree.
  EditManifest(dir, [](nlohmann::json& j) {
    j["system"]["states"].push_back({{"name", "extra"}, {"unit", "1"}});
    j["system"]["data_domain"]["lower"].push_back(0);
    j["system"]["data_domain"]["upper"].push_back(1);
  });
  ExpectRefused(dir, "shape");  // g is stored as 5 x 2, the manifest now says 6 x 2

  dir = FreshDir("unknown_key");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["lamda"] = 1; });
  ExpectRefused(dir, "unknown field 'lamda'");

  dir = FreshDir("format");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["format"] = "safed-model/0"; });
  ExpectRefused(dir, "format 'safed-model/0' is not 'safed-model/3'");

  // The previous version names no controller: refused with the command that regenerates it.
  dir = FreshDir("format1");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) {
    j["format"] = "safed-model/1";
    j.erase("controller");
  });
  ExpectRefused(dir, "regenerate the bundle with `safed train`");

  dir = FreshDir("controller");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["controller"]["kind"] = "pid"; });
  ExpectRefused(dir, "unknown controller kind 'pid'");

  dir = FreshDir("nocontroller");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j.erase("controller"); });
  ExpectRefused(dir, "controller");

  dir = FreshDir("lambda");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["lambda"] = -0.1; });
  ExpectRefused(dir, "lambda must be a positive number");

  dir = FreshDir("kind");
  WriteJackalLike(dir, rng);
  EditManifest(dir, [](nlohmann::json& j) { j["metric"]["kind"] = "magic"; });
  ExpectRefused(dir, "unknown metric kind 'magic'");

  ExpectRefused(FreshDir("empty"), "cannot read file");
}

// A jackal-shaped bundle whose disturbance bound reads only [x; u][{0, 1, 2, 5}].
void WriteSelectedDisturbance(const std::string& dir, Rng& rng) {
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 16, 5}, {Activation::kReLU, Activation::kIdentity}, rng), JackalG());
  const NetworkDisturbanceBound w(
      RandomMlp({4, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2, {0, 1, 2, 5});
  const CholeskyNetworkMetric metric(
      RandomMlp({3, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 8, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 2}, 5, 0.05);
  testing::WriteModelBundle(dir, "jackal", dyn, w, metric, 0.3277);
}

TEST(Bundle, DisturbanceInputsRoundTrip) {
  Rng rng(9);
  const std::string dir = FreshDir("w_inputs");
  WriteSelectedDisturbance(dir, rng);
  const nlohmann::json j = nlohmann::json::parse(ReadFileBytes(dir + "/model.json"));
  EXPECT_EQ(j["disturbance"]["inputs"], nlohmann::json({0, 1, 2, 5}));
  const ModelBundle b = LoadModelBundle(dir);
  const auto* w = dynamic_cast<const NetworkDisturbanceBound*>(b.disturbance.get());
  ASSERT_NE(w, nullptr);
  EXPECT_EQ(w->input_indices(), (std::vector<int>{0, 1, 2, 5}));
  EXPECT_EQ(w->net().input_dim(), 4);
  // Loading, writing and loading again: identical files and identical Evaluate bits.
  const std::string dir2 = FreshDir("w_inputs2");
  safed::WriteModelBundle(dir2, b.description, *b.dynamics, *b.disturbance, *b.metric, b.lambda,
                          b.provenance);
  EXPECT_EQ(ReadFileBytes(dir + "/model.json"), ReadFileBytes(dir2 + "/model.json"));
  const ModelBundle b2 = LoadModelBundle(dir2);
  for (int k = 0; k < 20; ++k) {
    const Eigen::VectorXd x = RandomVector(5, -2, 2, rng), u = RandomVector(2, -1, 1, rng);
    const Eigen::VectorXd wx = b.disturbance->Evaluate(x, u);
    EXPECT_EQ(b2.disturbance->Evaluate(x, u), wx);
    EXPECT_EQ(w->net().Forward(Eigen::Vector4d(x[0], x[1], x[2], u[0])), wx);
  }
  // A bound on all of [x; u] writes no "inputs" (existing bundles keep their bytes).
  const std::string dir3 = FreshDir("w_all_inputs");
  WriteJackalLike(dir3, rng);
  EXPECT_FALSE(
      nlohmann::json::parse(ReadFileBytes(dir3 + "/model.json"))["disturbance"].contains("inputs"));
  EXPECT_EQ(LoadModelBundle(dir3).disturbance->input_indices().size(), 7u);
}

// A network bound's "inputs" replaced by a bad value, and the refusal's message.
struct BadDisturbanceInputs {
  const char* name;  // the test's name
  nlohmann::json inputs;
  std::string message;
};
std::ostream& operator<<(std::ostream& o, const BadDisturbanceInputs& c) { return o << c.name; }

std::vector<BadDisturbanceInputs> BadDisturbanceInputsCases() {
  const std::string rule =
      "disturbance inputs must be a non-empty array of strictly increasing "
      "integers in [0, nx + nu = 7)";
  return {
      {"NotAnArray", "all", rule + ", got \"all\""},
      {"Empty", nlohmann::json::array(), rule + ", got []"},
      {"PastTheEnd", {0, 1, 2, 7}, rule + ", got 7 at position 3"},
      {"Negative", {-1, 1, 2, 5}, rule + ", got -1 at position 0"},
      {"Repeated", {0, 2, 2, 5}, rule + ", got 2 at position 2"},
      {"NotAnInteger", {0, 1, 2.5, 5}, rule + ", got 2.5 at position 2"},
      {"WrongCount", {0, 1, 2}, "disturbance inputs select 3 coordinates of [x; u], the network"},
  };
}

class BadDisturbanceInputsTest : public ::testing::TestWithParam<BadDisturbanceInputs> {};

TEST_P(BadDisturbanceInputsTest, AreRefusedNamingTheManifest) {
  const BadDisturbanceInputs& c = GetParam();
  Rng rng(10);
  const std::string dir = FreshDir(std::string("bad_w_inputs_") + c.name);
  WriteSelectedDisturbance(dir, rng);
  EditManifest(dir, [&](nlohmann::json& j) { j["disturbance"]["inputs"] = c.inputs; });
  ExpectRefused(dir, c.message);
  ExpectRefused(dir, "model.json");
}

INSTANTIATE_TEST_SUITE_P(Bundle, BadDisturbanceInputsTest,
                         ::testing::ValuesIn(BadDisturbanceInputsCases()),
                         [](const ::testing::TestParamInfo<BadDisturbanceInputs>& i) {
                           return std::string(i.param.name);
                         });

TEST(Bundle, DisturbanceInputsOfAConstantBoundAreRefused) {
  const std::string dir = FreshDir("constant_w_inputs");
  const LinearDynamics dyn(Eigen::MatrixXd::Identity(3, 3), Eigen::MatrixXd::Ones(3, 1),
                           Eigen::VectorXd::Zero(3));
  testing::WriteModelBundle(dir, "toy", dyn,
                            ConstantDisturbanceBound(Eigen::Vector3d(0.1, 0.2, 0.3), 1),
                            ConstantMetric(Eigen::MatrixXd::Identity(3, 3)), 1.0);
  ASSERT_NO_THROW(LoadModelBundle(dir));
  EditManifest(dir, [](nlohmann::json& j) { j["disturbance"]["inputs"] = {0}; });
  ExpectRefused(dir, "disturbance inputs are for kind 'network' only, the kind is 'constant'");
}

TEST(Bundle, ManifestWithADuplicateMemberIsRefused) {
  Rng rng(3);
  const std::string dir = FreshDir("duplicate_member");
  WriteJackalLike(dir, rng);
  std::string text = ReadFileBytes(dir + "/model.json");
  const auto pos = text.find('{');
  ASSERT_NE(pos, std::string::npos);
  text.insert(pos + 1, "\"system\": \"other\", ");
  WriteFileAtomic(dir + "/model.json", text);
  ExpectRefused(dir, "duplicate member name 'system'");
}

// Dynamics of a kind a bundle has no files for: xdot = -x + u.
class UnstorableDynamics final : public Dynamics {
 public:
  std::string kind() const override { return "unstorable"; }
  int state_dim() const override { return 3; }
  int input_dim() const override { return 1; }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override { return -x; }
  Eigen::MatrixXd G(const Eigen::VectorXd&) const override { return Eigen::MatrixXd::Ones(3, 1); }
  Eigen::MatrixXd DfDx(const Eigen::VectorXd&) const override {
    return -Eigen::MatrixXd::Identity(3, 3);
  }
  bool g_is_constant() const override { return true; }
};

TEST(Bundle, AComponentOfAnUnknownKindIsNotStored) {
  const std::string dir = FreshDir("unstorable");
  const ConstantDisturbanceBound w(Eigen::Vector3d(0.1, 0.2, 0.3), 1);
  const ConstantMetric metric(Eigen::MatrixXd::Identity(3, 3));
  try {
    testing::WriteModelBundle(dir, "toy", UnstorableDynamics(), w, metric, 1.0);
    FAIL() << "stored dynamics of an unknown kind";
  } catch (const InputError& e) {
    EXPECT_EQ(e.problem(), "cannot store dynamics of kind 'unstorable'") << e.what();
  }
}

TEST(Bundle, OrthogonalityByConstructionIsEnforced) {
  Rng rng(7);
  std::string dir = FreshDir("actuated_metric");
  WriteJackalLike(dir, rng, {0, 1, 3});  // v (state 3) is actuated
  ExpectRefused(dir, "metric depends on state 3, an actuated state");

  dir = FreshDir("g_structure");
  Eigen::MatrixXd g = JackalG();
  g(0, 0) = 0.1;  // input enters px_dot: B_perp is no longer [I; 0]
  WriteJackalLike(dir, rng, {0, 1, 2}, g);
  ExpectRefused(dir, "rows must be zero");
}

}  // namespace
}  // namespace safed

namespace safed {
namespace {

// A bundle with the bounded-gain controller: K_b and the position indices round-trip, and
// the gain's frame is the metric's.
TEST(Bundle, LinearGainControllerRoundTrips) {
  Rng rng(41);
  const std::string dir = FreshDir("gain");
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 16, 5}, {Activation::kReLU, Activation::kIdentity}, rng), JackalG());
  const ConstantDisturbanceBound w((Eigen::VectorXd(5) << 0.01, 0.01, 0.02, 0, 0).finished(), 2);
  const PlanarRotationMetric metric(Eigen::MatrixXd::Identity(5, 5) * 2.0, 0, 1, 2);
  const Eigen::MatrixXd k =
      Eigen::MatrixXd::NullaryExpr(2, 5, [&]() { return rng.Uniform(-1, 1); });
  const LinearFeedbackGain gain(k, metric);
  testing::WriteModelBundle(dir, "jackal", dyn, w, metric, 0.2, {}, DType::kF64, nullptr,
                            {&gain, nullptr, {0, 1}});
  const ModelBundle b = LoadModelBundle(dir);
  ASSERT_TRUE(b.gain);
  EXPECT_EQ(b.gain->k_body(), k);
  EXPECT_EQ(b.position_indices, (std::vector<int>{0, 1}));
  const Eigen::VectorXd x = (Eigen::VectorXd(5) << 0.1, 0.2, 0.7, 0.5, 0.0).finished();
  EXPECT_EQ(b.gain->K(x), gain.K(x));
  EXPECT_EQ(b.file_sha256.count("gain.safetensors"), 1u);

  EditManifest(dir, [](nlohmann::json& j) { j["controller"]["position_indices"] = {0, 0}; });
  ExpectRefused(dir, "controller.position_indices");
}

// A bundle with the flat-gain controller: the flat metric's P and the gain round-trip; the flat
// metric needs dynamics with flat outputs, the flat gain a flat metric.
TEST(Bundle, FlatGainControllerRoundTrips) {
  const std::string dir = FreshDir("flat");
  const Quad10dNominalDynamics dyn;
  const ConstantDisturbanceBound w(Eigen::VectorXd::Constant(10, 0.01), 4);
  Eigen::MatrixXd p = Eigen::MatrixXd::Identity(10, 10);
  p(0, 3) = p(3, 0) = 0.3;
  const FlatMetric metric(p, *dyn.flat_outputs());
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(4, 10);
  for (int axis = 0; axis < 3; ++axis)
    k(axis, axis) = -1, k(axis, 3 + axis) = -3, k(axis, 6 + axis) = -3;
  k(3, 9) = -2;
  const FlatFeedbackGain gain(k, *dyn.flat_outputs(), {0.01, Eigen::Vector4d(1, 0.5, 0.5, 0.5)});
  testing::WriteModelBundle(dir, "quad10d", dyn, w, metric, 0.1, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  const ModelBundle b = LoadModelBundle(dir);
  ASSERT_TRUE(b.flat_gain && b.flat_metric);
  EXPECT_EQ(b.flat_gain->k(), k);
  EXPECT_EQ(b.flat_metric->p(), p);
  EXPECT_EQ(&b.flat_gain->outputs(), b.dynamics->flat_outputs());
  EXPECT_TRUE(b.orthogonality_by_construction);
  EXPECT_EQ(ControllerKindOf(b), ControllerKind::kFlatGain);
  EXPECT_EQ(b.flat_gain->sampling().control_period_s, 0.01);
  EXPECT_EQ(b.flat_gain->sampling().nominal_input_abs, Eigen::Vector4d(1, 0.5, 0.5, 0.5));
  EditManifest(dir, [](nlohmann::json& j) { j["controller"].erase("control_period_s"); });
  ExpectRefused(dir, "control_period_s");
  testing::WriteModelBundle(dir, "quad10d", dyn, w, metric, 0.1, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  EditManifest(dir, [](nlohmann::json& j) { j["controller"]["nominal_input_abs"] = {1, 2}; });
  ExpectRefused(dir, "nominal_input_abs");
  testing::WriteModelBundle(dir, "quad10d", dyn, w, metric, 0.1, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});

  EditManifest(dir, [](nlohmann::json& j) { j["controller"]["position_indices"] = {0, 11}; });
  ExpectRefused(dir, "controller.position_indices");

  // The flat gain on a constant metric, and a flat metric on dynamics without flat outputs.
  const std::string other = FreshDir("flat2");
  const ConstantMetric constant(Eigen::MatrixXd::Identity(10, 10));
  testing::WriteModelBundle(other, "quad10d", dyn, w, constant, 0.1, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  ExpectRefused(other, "a flat_gain controller needs a flat metric");
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(10, 4);
  g.bottomRows(4).setIdentity();
  const LinearDynamics linear(Eigen::MatrixXd::Zero(10, 10), g, Eigen::VectorXd::Zero(10));
  testing::WriteModelBundle(other, "quad10d", linear, w, metric, 0.1, {}, DType::kF64, nullptr, {});
  ExpectRefused(other, "a flat metric needs dynamics with flat outputs");
  // The controller's position states are the description's.
  testing::WriteModelBundle(other, "quad10d", dyn, w, metric, 0.1, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  EditManifest(other, [](nlohmann::json& j) { j["controller"]["position_indices"] = {0, 1}; });
  ExpectRefused(
      other,
      "the controller's position_indices [0,1] differ from the system description's [0,1,2]");
}

// The thrust-vector model (not control-affine) round trips with its flat-gain controller,
// and every other controller is refused for it.
TEST(Bundle, ThrustVectorRoundTripsAndNeedsTheFlatGain) {
  const std::string dir = FreshDir("thrust");
  Eigen::MatrixXd a_v = Eigen::MatrixXd::Zero(3, 6);
  a_v.rightCols<3>() = Eigen::Vector3d(-0.2, -0.2, -0.25).asDiagonal();
  const ThrustVectorDynamics dyn(a_v, Eigen::Vector3d(0.01, 0.0, -0.02), 9.81);
  const ConstantDisturbanceBound w(Eigen::VectorXd::Constant(6, 0.05), 3);
  const FlatMetric metric(Eigen::MatrixXd::Identity(6, 6), *dyn.flat_outputs());
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(3, 6);
  for (int axis = 0; axis < 3; ++axis) k(axis, axis) = -4, k(axis, 3 + axis) = -4;
  const FlatFeedbackGain gain(k, *dyn.flat_outputs(), {0.01, Eigen::Vector3d(0.3, 0.3, 2.5)});
  testing::WriteModelBundle(dir, "crazyflie", dyn, w, metric, 0.3, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  const ModelBundle b = LoadModelBundle(dir);
  ASSERT_EQ(b.dynamics->kind(), "thrust_vector");
  const auto& back = dynamic_cast<const ThrustVectorDynamics&>(*b.dynamics);
  EXPECT_EQ(back.a_v(), a_v);
  EXPECT_EQ(back.c_v(), Eigen::Vector3d(0.01, 0.0, -0.02));
  EXPECT_EQ(back.gravity_mps2(), 9.81);
  EXPECT_EQ(b.flat_gain->k(), k);
  EditManifest(dir, [](nlohmann::json& j) { j["controller"] = {{"kind", "min_norm"}}; });
  ExpectRefused(dir, "are not control-affine: their controller must be flat_gain, not min_norm");
  testing::WriteModelBundle(dir, "crazyflie", dyn, w, metric, 0.3, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  EditManifest(dir, [](nlohmann::json& j) { j["dynamics"].erase("gravity_mps2"); });
  ExpectRefused(dir, "missing field 'gravity_mps2'");
  testing::WriteModelBundle(dir, "crazyflie", dyn, w, metric, 0.3, {}, DType::kF64, nullptr,
                            {nullptr, &gain, {0, 1, 2}});
  EditManifest(dir, [](nlohmann::json& j) { j["dynamics"]["gravity_mps2"] = -1; });
  ExpectRefused(dir, "gravity must be finite and > 0, got -1");
}

}  // namespace
}  // namespace safed

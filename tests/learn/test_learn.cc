// The learning pipeline: least squares, the constant CCM, the hinge-trained w, the
// strict configuration, and tiny end-to-end trainings loaded through the runtime.
// Links safed::learn (libtorch inside it); includes no libtorch header.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <filesystem>

#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "controller/flat_tube.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/systems.h"
#include "datasets/true_system.h"
#include "learn/learn.h"
#include "learn/train.h"
#include "models/bundle.h"
#include "models/thrust_vector.h"
#include "tests/learn/learn_test_util.h"
#include "tests/matrix_compare.h"
#include "verify/ccm.h"

namespace safed::learn {
namespace {

namespace fs = std::filesystem;
using safed::testing::CompareMatrices;

std::string Tmp(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return ::testing::TempDir() + "/safed_learn_" + info->name() + "_" + name;
}

Eigen::MatrixXd RandomMatrix(Rng& rng, int r, int c) {
  Eigen::MatrixXd m(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) m(i, j) = rng.Uniform(-1.0, 1.0);
  return m;
}

TEST(LeastSquares, RecoversAKnownLinearSystemExactly) {
  Rng rng(7);
  const int n = 6, m = 3, rows = 400;
  const Eigen::MatrixXd a = RandomMatrix(rng, n, n), b = RandomMatrix(rng, n, m);
  const Eigen::VectorXd c = RandomMatrix(rng, n, 1).col(0);
  const Eigen::MatrixXd x = RandomMatrix(rng, rows, n) * 2.0, u = RandomMatrix(rng, rows, m);
  Eigen::MatrixXd xdot = x * a.transpose() + u * b.transpose();
  xdot.rowwise() += c.transpose();
  const LinearFit fit = FitLinearLeastSquares(x, u, xdot, "synthetic");
  EXPECT_TRUE(CompareMatrices(fit.a, a, 1e-12));
  EXPECT_TRUE(CompareMatrices(fit.b, b, 1e-12));
  EXPECT_TRUE(CompareMatrices(fit.c, c, 1e-12));
  EXPECT_LT(fit.rms_residual, 1e-13);
}

TEST(LeastSquares, RefusesTooFewRowsAndDegenerateData) {
  const Eigen::MatrixXd x = Eigen::MatrixXd::Ones(5, 2), u = Eigen::MatrixXd::Ones(5, 1);
  EXPECT_THROW(FitLinearLeastSquares(x.topRows(3), u.topRows(3), x.topRows(3), "d.csv"),
               InputError);
  try {
    FitLinearLeastSquares(x, u, x, "d.csv");  // constant columns: rank 1
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.problem()).find("rank"), std::string::npos);
    EXPECT_EQ(e.location(), "d.csv");
  }
}

// p_dot = v, v_dot = -D v + u: the crazyflie's structure.
void DoubleIntegrator(Eigen::MatrixXd* a, Eigen::MatrixXd* b) {
  *a = Eigen::MatrixXd::Zero(6, 6);
  a->topRightCorner(3, 3).setIdentity();
  a->bottomRightCorner(3, 3) = Eigen::Vector3d(-0.21, -0.21, -0.23).asDiagonal();
  *b = Eigen::MatrixXd::Zero(6, 3);
  b->bottomRows(3).setIdentity();
}

TEST(ConstantCcm, ResultSatisfiesTheMatrixInequality) {
  Eigen::MatrixXd a, b;
  DoubleIntegrator(&a, &b);
  ConstantCcmOptions opt;
  opt.cond_max = 50.0;
  opt.lambda_tol = 1e-2;
  const ConstantCcmResult r = SolveConstantCcm(a, b, opt);
  ASSERT_TRUE(r.feasible);
  EXPECT_GT(r.lambda, 0.5);
  EXPECT_GE(r.lambda_infeasible, r.lambda);
  const LinearDynamics dyn(a, b, Eigen::VectorXd::Zero(6));
  const ConstantMetric metric(r.w);
  const Eigen::MatrixXd gp = AnnihilatorOfG(b);
  Rng rng(3);
  for (int i = 0; i < 10; ++i) {  // uniform in x (linear dynamics, constant metric)
    const Eigen::VectorXd x = RandomMatrix(rng, 6, 1).col(0) * 3.0;
    EXPECT_LE(MaxEigenvalueC1(dyn, metric, r.lambda, x, gp), -0.5 * opt.margin);
  }
  EXPECT_NEAR(MaxEigenvalueC1(dyn, metric, r.lambda, Eigen::VectorXd::Zero(6), gp), r.max_eig_c1,
              1e-12);
  const Eigen::VectorXd ew = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(r.w).eigenvalues();
  EXPECT_GT(ew[0], 0.0);
  EXPECT_LE(ew[5] / ew[0], 1.01 * opt.cond_max);
  // A looser condition-number bound admits a faster rate.
  opt.cond_max = 400.0;
  const ConstantCcmResult r2 = SolveConstantCcm(a, b, opt);
  ASSERT_TRUE(r2.feasible);
  EXPECT_GT(r2.lambda, r.lambda);
}

TEST(ConstantCcm, RobustSetSatisfiesEveryInequality) {
  // Two double integrators with different couplings: one W must serve both, so the rate is
  // at most what either allows alone, and both inequalities hold with the margin.
  Eigen::MatrixXd a, b;
  DoubleIntegrator(&a, &b);
  Eigen::MatrixXd a2 = a;
  a2(0, 1) += 0.5;
  a2(1, 0) -= 0.3;
  ConstantCcmOptions opt;
  opt.cond_max = 50.0;
  opt.lambda_tol = 1e-2;
  const ConstantCcmResult one = SolveConstantCcm(a, b, opt);
  const ConstantCcmResult both = SolveRobustConstantCcm({a, a2}, b, opt);
  ASSERT_TRUE(one.feasible);
  ASSERT_TRUE(both.feasible);
  EXPECT_LE(both.lambda, one.lambda + opt.lambda_tol);
  const ConstantMetric metric(both.w);
  const Eigen::MatrixXd gp = AnnihilatorOfG(b);
  double worst = -1e300;
  for (const Eigen::MatrixXd& ai : {a, a2}) {
    const LinearDynamics dyn(ai, b, Eigen::VectorXd::Zero(6));
    const double e = MaxEigenvalueC1(dyn, metric, both.lambda, Eigen::VectorXd::Zero(6), gp);
    EXPECT_LE(e, -0.5 * opt.margin);
    worst = std::max(worst, e);
  }
  EXPECT_NEAR(worst, both.max_eig_c1, 1e-12);
}

TEST(ConstantCcm, UnstabilisableDirectionIsInfeasible) {
  // x0_dot = x0 (unstable, not actuated, not coupled): no lambda >= 0 works.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 2), b = Eigen::MatrixXd::Zero(2, 1);
  a(0, 0) = 1.0;
  b(1, 0) = 1.0;
  ConstantCcmOptions opt;
  opt.lambda_tol = 0.1;
  EXPECT_FALSE(SolveConstantCcm(a, b, opt).feasible);
}

TEST(Hinge, BoundHoldsOnHeldOutDataAndRuntimeReproducesTorch) {
  Rng rng(11);
  auto make = [&](int rows, Eigen::MatrixXd* x, Eigen::MatrixXd* u, Eigen::MatrixXd* r) {
    *x = RandomMatrix(rng, rows, 2);
    *u = RandomMatrix(rng, rows, 1);
    *r = Eigen::MatrixXd(rows, 2);
    for (int i = 0; i < rows; ++i) {
      const double b0 = 0.05 + 0.1 * std::abs((*x)(i, 0)), b1 = 0.02;
      (*r)(i, 0) = std::abs(rng.Uniform(-b0, b0));
      (*r)(i, 1) = std::abs(rng.Uniform(-b1, b1));
    }
  };
  Eigen::MatrixXd x, u, r, xv, uv, rv;
  make(4000, &x, &u, &r);
  make(4000, &xv, &uv, &rv);
  MlpSpec spec;
  spec.hidden = {32, 32};
  FitOptions opt;
  opt.epochs = 40;
  opt.lr = 3e-3;
  opt.batch_size = 200;
  opt.seed = 5;
  double repro = 1.0;
  opt.reproduction_error = &repro;
  const Mlp w = TrainDisturbanceNetwork(x, u, r, spec, 0.001, opt, {});
  EXPECT_LT(repro, 1e-12);
  EXPECT_EQ(w.output_activation(), Activation::kSoftplus);
  Eigen::MatrixXd xu(xv.rows(), 3);
  xu << xv, uv;
  const Eigen::MatrixXd wv = w.ForwardBatch(xu.transpose()).transpose();
  int all = 0;
  for (int i = 0; i < xv.rows(); ++i) all += (rv.row(i).array() <= wv.row(i).array()).all();
  EXPECT_GE(static_cast<double>(all) / xv.rows(), 0.99);
  EXPECT_TRUE((wv.array() >= 0.0).all());
  // Tight: on average no more than twice the true bound.
  EXPECT_LT(wv.col(1).mean(), 0.04);
  // libtorch's forward pass with the exported weights gives the runtime's outputs.
  const Eigen::MatrixXd wt = TorchForward(w, xu.topRows(50));
  EXPECT_TRUE(CompareMatrices(wt, wv.topRows(50), 1e-13));
  // Deterministic for a seed.
  const Mlp w2 = TrainDisturbanceNetwork(x, u, r, spec, 0.001, opt, {});
  EXPECT_EQ(w2.layers().back().weight, w.layers().back().weight);
}

TEST(Config, StrictWithLocatedErrors) {
  auto expect = [](const nlohmann::json& user, const std::string& field, const std::string& what) {
    try {
      MergeTrainConfig("crazyflie", user, "cfg.json");
      ADD_FAILURE() << user.dump();
    } catch (const InputError& e) {
      EXPECT_EQ(e.location(), "cfg.json: field '" + field + "'") << e.what();
      EXPECT_NE(e.problem().find(what), std::string::npos) << e.what();
    }
  };
  expect({{"w", {{"epochs", -1}}}}, "w.epochs", "negative");
  expect({{"w", {{"hidden", {16, 0}}}}}, "w.hidden", "at least 1");
  expect({{"w", {{"bogus", 1}}}}, "w.bogus", "unknown key");
  expect({{"bogus", 1}}, "bogus", "unknown key");
  expect({{"ccm", {{"cond_max", 0.5}}}}, "ccm.cond_max", "exceed 1");
  expect({{"w", {{"lr", 0}}}}, "w.lr", "positive");
  expect({{"w", {{"activation", "gelu"}}}}, "w.activation", "unknown activation");
  const nlohmann::json ok = MergeTrainConfig("crazyflie", {{"w", {{"epochs", 3}}}}, "cfg.json");
  EXPECT_EQ(ok["w"]["epochs"], 3);
  EXPECT_EQ(ok["w"]["hidden"], DefaultTrainConfig("crazyflie")["w"]["hidden"]);
  EXPECT_THROW(DefaultTrainConfig("toy1d"), InputError);
}

void Generate(const std::string& system, std::int64_t rows, std::uint64_t seed,
              JackalTerrain terrain, const std::string& path,
              SampleMode mode = SampleMode::kRollout) {
  GenerateOptions g;
  g.system = system;
  g.num_samples = rows;
  g.seed = seed;
  g.mode = mode;
  g.terrain = terrain;
  WriteDataset(GenerateDataset(g), path);
}

// A quiet training request for `system` on `data` with the config file `cfg`, into `out`
// (removed first).
TrainRequest Request(const std::string& system, const std::string& data, const std::string& cfg,
                     const std::string& out) {
  fs::remove_all(out);
  TrainRequest req;
  req.system = system;
  req.data = data;
  req.out_dir = out;
  req.config_path = cfg;
  req.quiet = true;
  return req;
}

// RunTraining(req) must throw an InputError containing every fragment and leave no bundle.
void ExpectRefusedWithoutBundle(const TrainRequest& req,
                                const std::vector<std::string>& fragments) {
  try {
    RunTraining(req);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    for (const std::string& f : fragments) {
      EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  }
  EXPECT_FALSE(fs::exists(req.out_dir + "/model.json"));
}

TEST(EndToEnd, TinyCrazyflieBundleLoadsAndHolds) {
  const std::string train = Tmp("train.csv"), val = Tmp("val.csv"), cfg = Tmp("cfg.json"),
                    out = Tmp("bundle");
  // The paper's design (a linear model, a constant CCM, the network w) at its data sizes
  // (5,700 training, 10,800 validation rows); only the bisection tolerance and the number of domain
  // centres are reduced. (With 2,000 rows and a smaller w, held-out coverage measured 98.5 %: below
  // the 99 % target.)
  Generate("crazyflie", 5700, 11, JackalTerrain::kMixed, train);
  Generate("crazyflie", 10800, 12, JackalTerrain::kMixed, val);
  WriteFileAtomic(cfg, R"({"dynamics": "linear", "metric": "constant", "w_kind": "network",
                           "ccm": {"lambda_tol": 0.05}, "domain": {"max_centers": 300}})");
  TrainRequest req = Request("crazyflie", train, cfg, out);
  req.validation_data = val;
  req.seed = 3;
  const nlohmann::json q = RunTraining(req);
  const ModelBundle b = LoadModelBundle(out);
  EXPECT_EQ(b.system, "crazyflie");
  EXPECT_EQ(b.dynamics->kind(), "linear");
  EXPECT_EQ(b.metric->kind(), "constant");
  EXPECT_GT(b.lambda, 0.0);
  EXPECT_EQ(b.domain["x"]["kind"], "ball_union");
  EXPECT_EQ(b.provenance["seed"], "3");
  EXPECT_EQ(b.provenance["training_data"]["sha256"].get<std::string>().size(), 64u);
  // The learned CCM: the matrix inequality holds exactly (constant metric, linear model).
  const Eigen::MatrixXd gp = AnnihilatorOfG(b.dynamics->G(Eigen::VectorXd::Zero(6)));
  EXPECT_LT(MaxEigenvalueC1(*b.dynamics, *b.metric, b.lambda, Eigen::VectorXd::Zero(6), gp), 0.0);
  EXPECT_EQ(q["c1"]["fraction_negative"], 1.0);
  // The hinge condition on held-out data.
  EXPECT_GE(q["hinge_validation"]["fraction_all_components"].get<double>(), 0.99) << q.dump(2);
  // No temporary folder left beside the bundle.
  for (const auto& e : fs::directory_iterator(fs::path(out).parent_path())) {
    EXPECT_EQ(e.path().filename().string().find(".safed_learn_TinyCrazyflie"), std::string::npos);
  }
}

// The default crazyflie design: the thrust-vector model (its drag by least squares), the
// flat-gain controller and its box tube on the trusted box, at the paper's training size.
TEST(EndToEnd, CrazyflieThrustVectorBundle) {
  const std::string train = Tmp("train.csv"), out = Tmp("bundle");
  Generate("crazyflie", 5700, 11, JackalTerrain::kMixed, train);
  const nlohmann::json q = RunTraining(Request("crazyflie", train, "", out));
  const ModelBundle b = LoadModelBundle(out);
  ASSERT_EQ(b.dynamics->kind(), "thrust_vector");
  EXPECT_FALSE(b.dynamics->control_affine());
  ASSERT_TRUE(b.flat_gain && b.flat_metric);
  EXPECT_EQ(b.domain["x"]["kind"], "box");
  // The learned drag is the stand-in's (datasets/systems.h: 0.21, 0.21, 0.23 per s).
  const auto& tv = dynamic_cast<const ThrustVectorDynamics&>(*b.dynamics);
  const Eigen::Vector3d drag(0.21, 0.21, 0.23);
  EXPECT_TRUE(CompareMatrices(tv.a_v().rightCols<3>().diagonal(), -drag, 0.02)) << tv.a_v();
  EXPECT_LT(FlatContractionC1(*b.flat_gain, b.flat_metric->p(), b.lambda), 0.0);
  // The design's box: every position axis within 0.1 m, the feedback inside U's room.
  const std::vector<double> h = q["ccm_solver"]["state_half_widths"];
  for (int k = 0; k < 3; ++k) EXPECT_LT(h[k], 0.1) << k;
  EXPECT_GE(q["hinge_training"]["fraction_all_components"].get<double>(), 1.0);
  // Another design needs the flat-gain metric: refused with the field named.
  const std::string cfg = Tmp("cfg.json");
  WriteFileAtomic(cfg, R"({"metric": "constant"})");
  EXPECT_THROW(RunTraining(Request("crazyflie", train, cfg, Tmp("other"))), InputError);
  // The recipe follows the model's kind: a kind of another shape is refused, naming both.
  WriteFileAtomic(cfg, R"({"dynamics": "known_nominal"})");
  ExpectRefusedWithoutBundle(
      Request("crazyflie", train, cfg, Tmp("other")),
      {"dynamics 'known_nominal' (the quadrotor's) has 10 states and 4 inputs; the "
       "system has 6 states and 3 inputs",
       "config: field 'dynamics'"});
  // A kind whose recipe reads sections the system's config has not: an InputError naming it.
  WriteFileAtomic(cfg, R"({"dynamics": "network_f_constant_g", "metric": "planar"})");
  ExpectRefusedWithoutBundle(Request("crazyflie", train, cfg, Tmp("other")),
                             {"the configuration lacks what its dynamics and w kinds need", "'f'"});
}

// Trains a tiny jackal bundle (f 32-32, 5 epochs; the neural metric, 3 epochs) on 1,000
// smooth-floor and 1,000 mixed-terrain rows into Tmp(tag + "bundle"), with `w_config` (the
// config's w entries) added; returns the quality summary.
nlohmann::json TrainTinyJackal(const std::string& tag, const std::string& w_config) {
  const std::string train = Tmp(tag + "train.csv"), wtrain = Tmp(tag + "w.csv"),
                    cfg = Tmp(tag + "cfg.json"), out = Tmp(tag + "bundle");
  Generate("jackal", 1000, 21, JackalTerrain::kSmooth, train);
  Generate("jackal", 1000, 22, JackalTerrain::kMixed, wtrain);
  WriteFileAtomic(cfg, R"({"f": {"hidden": [32, 32], "epochs": 5}, "metric": "neural",
                           "ccm": {"diag_hidden": [16], "offdiag_hidden": [16],
                                   "lambda_hidden": [8], "epochs": 3, "points_per_epoch": 512})" +
                           w_config + "}");
  TrainRequest req = Request("jackal", train, cfg, out);
  req.disturbance_data = wtrain;
  return RunTraining(req);
}

TEST(EndToEnd, TinyJackalBundleLoadsThroughTheRuntime) {
  const nlohmann::json q =
      TrainTinyJackal("", R"(, "w_kind": "network", "w": {"hidden": [16], "epochs": 5})");
  const std::string out = Tmp("bundle");
  const ModelBundle b = LoadModelBundle(out);
  EXPECT_EQ(b.dynamics->kind(), "network_f_constant_g");
  EXPECT_EQ(b.metric->kind(), "cholesky_network");
  EXPECT_TRUE(b.orthogonality_by_construction);
  EXPECT_GT(b.lambda, 0.0);
  EXPECT_EQ(b.domain["x"]["kind"], "box");
  EXPECT_LT(q["f_reproduction_max_abs"].get<double>(), 1e-10);
  EXPECT_LT(q["w_reproduction_max_abs"].get<double>(), 1e-12);
  EXPECT_EQ(q["c1"]["points"], 100000);
  // Orthogonality holds to round-off.
  const Eigen::MatrixXd gp = AnnihilatorOfG(b.dynamics->G(Eigen::VectorXd::Zero(5)));
  Eigen::VectorXd x(5);
  x << 0.3, -1.0, 0.4, 0.8, 0.1;
  EXPECT_LT(OrthogonalityResidual(*b.dynamics, *b.metric, x, gp), 1e-12);
}

// The jackal's default w: constant, per component 1.02 times the largest |xdot - hhat| over
// the w rows, at least the floor 0.1 (the exact rows v, omega), so every w row is covered.
TEST(EndToEnd, TinyJackalConstantWCoversItsRows) {
  const nlohmann::json q = TrainTinyJackal("c", "");
  const std::string out = Tmp("cbundle"), wtrain = Tmp("cw.csv");
  const ModelBundle b = LoadModelBundle(out);
  EXPECT_EQ(b.disturbance->kind(), "constant");
  const Dataset w = ReadDataset(wtrain, MakeTrueSystem("jackal")->description());
  Eigen::VectorXd largest = Eigen::VectorXd::Zero(5);
  for (Eigen::Index i = 0; i < w.size(); ++i) {
    const Eigen::VectorXd x = w.x.row(i).transpose(), u = w.u.row(i).transpose();
    const Eigen::VectorXd e =
        (w.xdot.row(i).transpose() - b.dynamics->F(x) - b.dynamics->G(x) * u).cwiseAbs();
    largest = largest.cwiseMax(e);
  }
  const Eigen::VectorXd wb =
      b.disturbance->Evaluate(Eigen::VectorXd::Zero(5), Eigen::VectorXd::Zero(2));
  for (int k = 0; k < 5; ++k) {
    EXPECT_NEAR(wb[k], std::max(1.02 * largest[k], 0.1), 1e-12) << "component " << k;
  }
  EXPECT_GT(wb[0], 0.1);  // the rough patch's rows set the planar components
  EXPECT_EQ(q["hinge_training"]["fraction_all_components"].get<double>(), 1.0);
}

TEST(PlanarCcm, ContractsOnFreshStatesOfTheTrueJackal) {
  // For the true model C1 has the eigenvalues of an LMI in P that is affine in (v, omega) and
  // independent of the pose, so a P found on a few states must hold on every fresh state.
  const testing::TrueJackalNominal dyn;
  const Box dx = Jackal(JackalTerrain::kSmooth).data_domain();
  PlanarCcmOptions o;
  o.sdp.cond_max = 20.0;
  o.sdp.margin = 0.02;
  o.sdp.lambda_upper = 2.0;
  o.sdp.lambda_tol = 0.01;
  o.sdp.lambda_fraction = 0.5;
  o.initial_points = 8;
  o.check_points = 2000;
  o.rounds = 3;
  const PlanarCcmResult r = TrainPlanarCcm(dyn, dx, o);
  ASSERT_TRUE(r.metric);
  EXPECT_GT(r.lambda, 0.05);
  EXPECT_TRUE(r.info["feasible"].get<bool>());
  const Eigen::MatrixXd gp = AnnihilatorOfG(dyn.G(dx.lower));
  Rng rng(77);
  for (int i = 0; i < 5000; ++i) {
    const Eigen::VectorXd x = dx.Sample(rng);
    ASSERT_LT(MaxEigenvalueC1(dyn, *r.metric, r.lambda, x, gp), -0.25 * o.sdp.margin)
        << x.transpose();
  }
  const Eigen::VectorXd pe =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(r.metric->p()).eigenvalues();
  EXPECT_LE(pe[4] / pe[0], 1.01 * o.sdp.cond_max);
}

TEST(PlanarCcm, TrainingRefusesWhenTheSdpIsInfeasible) {
  // A barely trained f (5 epochs) has Jacobians no single P contracts: a located InputError,
  // no bundle.
  const std::string train = Tmp("ptrain.csv"), cfg = Tmp("pcfg.json"), out = Tmp("pbundle");
  Generate("jackal", 1000, 31, JackalTerrain::kSmooth, train);
  WriteFileAtomic(cfg, R"({"f": {"hidden": [16], "epochs": 2}, "w": {"hidden": [8], "epochs": 2},
                           "planar_ccm": {"initial_points": 8, "check_points": 500, "rounds": 2,
                                          "lambda_tol": 0.05}})");
  ExpectRefusedWithoutBundle(Request("jackal", train, cfg, out), {"planar CCM is infeasible"});
}

// The paper's neural CCM on quad10d's known nominal model ("metric": "neural"): W of
// (vx, vy, vz) only, trained briefly; it loads through the runtime with orthogonality to
// round-off and its quality figures recorded (a tiny run: no contraction claim).
TEST(EndToEnd, TinyQuad10dNeuralCcmLoadsThroughTheRuntime) {
  const std::string train = Tmp("nqtrain.csv"), cfg = Tmp("nqcfg.json"), out = Tmp("nqbundle");
  Generate("quad10d", 2000, 43, JackalTerrain::kMixed, train, SampleMode::kUniform);
  WriteFileAtomic(cfg, R"({"metric": "neural",
                           "domain": {"thrust_min_over_g": 0.8, "thrust_max_over_g": 1.25, "max_tilt_rad": 0.5236},
                           "neural_ccm": {"diag_hidden": [8], "offdiag_hidden": [8],
                                          "lambda_hidden": [4], "epochs": 2, "points_per_epoch": 512}})");
  TrainRequest req = Request("quad10d", train, cfg, out);
  const nlohmann::json q = RunTraining(req);
  const ModelBundle b = LoadModelBundle(out);
  EXPECT_EQ(b.dynamics->kind(), "known_nominal");
  EXPECT_EQ(b.metric->kind(), "cholesky_network");
  EXPECT_EQ(b.metric->input_indices(), (std::vector<int>{3, 4, 5}));
  EXPECT_TRUE(b.orthogonality_by_construction);
  EXPECT_DOUBLE_EQ(b.lambda, 1.29);  // the configured constant rate (the paper's)
  EXPECT_EQ(q["c1"]["points"], 100000);
  const Eigen::MatrixXd gp = AnnihilatorOfG(b.dynamics->G(Eigen::VectorXd::Zero(10)));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(10);
  x << 0.3, -1.0, 0.4, 0.8, 0.1, -0.5, 9.81, 0.1, -0.2, 0.5;
  EXPECT_LT(OrthogonalityResidual(*b.dynamics, *b.metric, x, gp), 1e-12);
  // A metric name that is not quad10d's: a located error before any training.
  WriteFileAtomic(cfg, R"({"metric": "planar"})");
  ExpectRefusedWithoutBundle(Request("quad10d", train, cfg, Tmp("nqbad")), {"metric", "planar"});
}

TEST(EndToEnd, TinyQuad10dBundleHasAConstantCcmAndAConstantW) {
  // The known nominal model, w constant, W by the robust SDP on a small near-hover box; the
  // SDP budget is reduced (few states, coarse bisection), not the checks.
  const std::string train = Tmp("qtrain.csv"), val = Tmp("qval.csv"), cfg = Tmp("qcfg.json"),
                    out = Tmp("qbundle");
  Generate("quad10d", 30000, 41, JackalTerrain::kMixed, train, SampleMode::kUniform);
  Generate("quad10d", 30000, 42, JackalTerrain::kMixed, val, SampleMode::kUniform);
  WriteFileAtomic(cfg, R"({"metric": "constant",
                           "ccm": {"cond_max": 20, "initial_points": 8, "check_points": 2000,
                                   "rounds": 2, "lambda_upper": 1.0, "lambda_tol": 0.25},
                           "domain": {"max_tilt_rad": 0.35, "thrust_max_over_g": 1.25}})");
  TrainRequest req = Request("quad10d", train, cfg, out);
  req.validation_data = val;
  req.seed = 5;
  const nlohmann::json q = RunTraining(req);
  const ModelBundle b = LoadModelBundle(out);
  EXPECT_EQ(b.dynamics->kind(), "known_nominal");
  EXPECT_EQ(b.metric->kind(), "constant");
  ASSERT_EQ(b.disturbance->kind(), "constant");
  EXPECT_GT(b.lambda, 0.0);
  // D_x: the data domain with thrust and tilt narrowed as configured.
  EXPECT_DOUBLE_EQ(b.domain["x"]["upper"][7].get<double>(), 0.35);
  EXPECT_DOUBLE_EQ(b.domain["x"]["lower"][8].get<double>(), -0.35);
  EXPECT_DOUBLE_EQ(b.domain["x"]["upper"][6].get<double>(), 1.25 * 9.81);
  // w: at least the floor; the hinge condition on held-out rows in D (the issue's 99 %).
  const Eigen::VectorXd w =
      b.disturbance->Evaluate(Eigen::VectorXd::Zero(10), Eigen::VectorXd::Zero(4));
  EXPECT_GE(w.minCoeff(), 1e-3);
  EXPECT_GE(q["hinge_validation"]["fraction_all_components"].get<double>(), 0.99) << q.dump(2);
  // The CCM on fresh states of D_x, independently of the training's own check.
  const std::vector<double> lo = b.domain["x"]["lower"], hi = b.domain["x"]["upper"];
  const Box dx{Eigen::Map<const Eigen::VectorXd>(lo.data(), 10),
               Eigen::Map<const Eigen::VectorXd>(hi.data(), 10)};
  const Eigen::MatrixXd gp = AnnihilatorOfG(b.dynamics->G(dx.lower));
  Rng rng(78);
  int violations = 0;
  for (int i = 0; i < 5000; ++i) {
    if (MaxEigenvalueC1(*b.dynamics, *b.metric, b.lambda, dx.Sample(rng), gp) >= 0.0) ++violations;
  }
  EXPECT_LE(violations, 5);  // the issue's 99.9 %
  EXPECT_GE(q["c1"]["fraction_negative"].get<double>(), 0.999);
}

TEST(EndToEnd, TinyQuad10dDefaultIsTheFlatGainDesign) {
  // The default: the flat-coordinate controller and metric, designed against the trained
  // constant w (docs/tracking.md, "Flat coordinates").
  const std::string train = Tmp("qftrain.csv"), out = Tmp("qfbundle");
  Generate("quad10d", 30000, 44, JackalTerrain::kMixed, train, SampleMode::kUniform);
  TrainRequest req = Request("quad10d", train, "", out);
  req.seed = 6;
  const nlohmann::json q = RunTraining(req);
  const ModelBundle b = LoadModelBundle(out);
  ASSERT_TRUE(b.flat_gain && b.flat_metric);
  EXPECT_EQ(b.metric->kind(), "flat");
  EXPECT_EQ(ControllerKindOf(b), ControllerKind::kFlatGain);
  EXPECT_EQ(b.position_indices, (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(b.orthogonality_by_construction);
  EXPECT_LT(q["c1"]["max_eig_c1"].get<double>(), 0.0);
  EXPECT_LT(FlatContractionC1(*b.flat_gain, b.flat_metric->p(), b.lambda), 0.0);
  // The designed box tube, from the provenance: every position axis within 0.2 m.
  const std::vector<double> h = q["ccm_solver"]["state_half_widths"];
  for (int k = 0; k < 3; ++k) EXPECT_LE(h[k], 0.2) << "axis " << k;
  // A bad design option is a located error before any bundle is written.
  const std::string cfg = Tmp("qfcfg.json");
  WriteFileAtomic(cfg, R"({"flat_gain": {"rates_per_s": [1.0, -2.0]}})");
  ExpectRefusedWithoutBundle(Request("quad10d", train, cfg, Tmp("qfbad")), {"rates_per_s"});
}

TEST(EndToEnd, Quad10dTrustedBoxOutsideTheDataDomainIsALocatedError) {
  const std::string train = Tmp("qtrain.csv"), cfg = Tmp("qcfg.json"), out = Tmp("qbundle");
  Generate("quad10d", 2000, 43, JackalTerrain::kMixed, train, SampleMode::kUniform);
  WriteFileAtomic(cfg, R"({"domain": {"thrust_max_over_g": 3.0}})");
  ExpectRefusedWithoutBundle(Request("quad10d", train, cfg, out),
                             {"leaves the data domain", "'domain'"});
}

}  // namespace
}  // namespace safed::learn

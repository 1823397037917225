// Network training with libtorch (the only translation unit of safed that includes it, with
// tests/models/test_torch_interop.cc and tests/learn/test_learn_torch.cc).
//
// Every network is an nn.Sequential of Linear and activation modules, trained in float64 on
// one thread (torch::set_num_threads(1); deterministic for a seed). Inputs are standardised
// (per-column mean and standard deviation of the training inputs) inside the model; on export
// the standardisation is folded into the first Linear layer (W' = W diag(1/s),
// b' = b - W' m) and, for an identity output, the target scaling into the last
// (W' = diag(s) W, b' = s * b + m), so the runtime Mlp (models/mlp.h) computes the same
// function from the raw inputs. The reproduction error is measured after export.
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "learn/learn.h"
#include "verify/ccm.h"

namespace safed::learn {
namespace {

using Terms = std::vector<std::pair<std::string, double>>;

torch::Tensor ToTorch(const Eigen::MatrixXd& m) {
  // Eigen is column-major; build row-major N x d.
  torch::Tensor t = torch::empty({m.rows(), m.cols()}, torch::kFloat64);
  auto acc = t.accessor<double, 2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) acc[i][j] = m(i, j);
  return t;
}

Eigen::MatrixXd ToEigen(const torch::Tensor& t_in) {
  torch::Tensor t = t_in.detach().to(torch::kFloat64).contiguous();
  if (t.dim() == 1) t = t.unsqueeze(1);
  Eigen::MatrixXd m(t.size(0), t.size(1));
  auto acc = t.accessor<double, 2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) m(i, j) = acc[i][j];
  return m;
}

Activation ParseHidden(const std::string& name) {
  if (name == "relu") return Activation::kReLU;
  if (name == "tanh") return Activation::kTanh;
  if (name == "softplus") return Activation::kSoftplus;
  throw InputError("unknown activation '" + name + "' (relu, tanh, softplus)", "config");
}

// A Sequential mirroring models/mlp.h's layout, plus the layer list for export.
struct Net {
  torch::nn::Sequential seq;
  std::vector<torch::nn::Linear> linears;
  std::vector<Activation> acts;     // after each linear
  torch::Tensor in_mean, in_std;    // 1 x d
  torch::Tensor out_mean, out_std;  // 1 x o (identity output only; else 0 and 1)
};

Net BuildNet(int in, int out, const MlpSpec& spec, Activation output) {
  Net net;
  int width = in;
  std::vector<int> sizes = spec.hidden;
  sizes.push_back(out);
  const Activation hidden = ParseHidden(spec.activation);
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    torch::nn::Linear lin(width, sizes[i]);
    lin->to(torch::kFloat64);
    net.seq->push_back(lin);
    net.linears.push_back(lin);
    const Activation act = i + 1 < sizes.size() ? hidden : output;
    net.acts.push_back(act);
    if (act == Activation::kReLU) net.seq->push_back(torch::nn::ReLU());
    if (act == Activation::kTanh) net.seq->push_back(torch::nn::Tanh());
    if (act == Activation::kSoftplus) net.seq->push_back(torch::nn::Softplus());
    width = sizes[i];
  }
  net.in_mean = torch::zeros({1, in}, torch::kFloat64);
  net.in_std = torch::ones({1, in}, torch::kFloat64);
  net.out_mean = torch::zeros({1, out}, torch::kFloat64);
  net.out_std = torch::ones({1, out}, torch::kFloat64);
  return net;
}

void SetInputScaling(Net& net, const torch::Tensor& x) {
  net.in_mean = x.mean(0, true);
  net.in_std = x.std(0, /*unbiased=*/false, /*keepdim=*/true).clamp_min(1e-8);
  // A constant column (std ~ 0) is centred only.
  net.in_std =
      torch::where(x.std(0, false, true) < 1e-12, torch::ones_like(net.in_std), net.in_std);
}

torch::Tensor Forward(Net& net, const torch::Tensor& x) {
  torch::Tensor z = net.seq->forward((x - net.in_mean) / net.in_std);
  return z * net.out_std + net.out_mean;
}

torch::Tensor Act(Activation a, const torch::Tensor& z) {
  switch (a) {
    case Activation::kReLU:
      return torch::relu(z);
    case Activation::kTanh:
      return torch::tanh(z);
    case Activation::kSoftplus:
      return torch::nn::functional::softplus(z);
    case Activation::kIdentity:
      return z;
  }
  return z;
}
torch::Tensor ActDerivative(Activation a, const torch::Tensor& z) {
  switch (a) {
    case Activation::kReLU:
      return (z > 0).to(torch::kFloat64);
    case Activation::kTanh:
      return 1.0 - torch::tanh(z).pow(2);
    case Activation::kSoftplus:  // PyTorch's threshold 20: linear above
      return torch::where(z > 20.0, torch::ones_like(z), torch::sigmoid(z));
    case Activation::kIdentity:
      return torch::ones_like(z);
  }
  return torch::ones_like(z);
}

// Forward mode through the network: outputs y and the directional derivative (dy/dx) v,
// both differentiable with respect to the parameters. x, v: B x d.
std::pair<torch::Tensor, torch::Tensor> ForwardTangent(Net& net, const torch::Tensor& x,
                                                       const torch::Tensor& v) {
  torch::Tensor a = (x - net.in_mean) / net.in_std;
  torch::Tensor da = v / net.in_std;
  for (std::size_t i = 0; i < net.linears.size(); ++i) {
    const torch::Tensor z = net.linears[i]->forward(a);
    const torch::Tensor dz = torch::matmul(da, net.linears[i]->weight.t());
    a = Act(net.acts[i], z);
    da = ActDerivative(net.acts[i], z) * dz;
  }
  return {a * net.out_std + net.out_mean, da * net.out_std};
}

Mlp Export(const Net& net) {
  std::vector<DenseLayer> layers;
  for (std::size_t i = 0; i < net.linears.size(); ++i) {
    DenseLayer layer;
    layer.weight = ToEigen(net.linears[i]->weight);
    layer.bias = ToEigen(net.linears[i]->bias).col(0);
    layer.activation = net.acts[i];
    layers.push_back(std::move(layer));
  }
  // Fold the input standardisation into the first layer.
  const Eigen::VectorXd m = ToEigen(net.in_mean).row(0).transpose();
  const Eigen::VectorXd s = ToEigen(net.in_std).row(0).transpose();
  DenseLayer& first = layers.front();
  first.weight = first.weight * s.cwiseInverse().asDiagonal();
  first.bias = first.bias - first.weight * m;
  DenseLayer& last = layers.back();
  if (last.activation == Activation::kIdentity) {
    const Eigen::VectorXd om = ToEigen(net.out_mean).row(0).transpose();
    const Eigen::VectorXd os = ToEigen(net.out_std).row(0).transpose();
    last.weight = os.asDiagonal() * last.weight;
    last.bias = os.cwiseProduct(last.bias) + om;
  }
  return Mlp(std::move(layers), "trained network");
}

double ReproductionError(Net& net, const Mlp& mlp, const torch::Tensor& x) {
  torch::NoGradGuard guard;
  const Eigen::MatrixXd yt = ToEigen(Forward(net, x));
  const Eigen::MatrixXd ye = mlp.ForwardBatch(ToEigen(x).transpose()).transpose();
  return (yt - ye).cwiseAbs().maxCoeff();
}

void Setup(std::uint64_t seed) {
  torch::set_num_threads(1);
  torch::manual_seed(seed);
}

// Minibatch Adam over the rows of `inputs`; `loss_fn(batch indices)` returns the loss and
// its terms. Reshuffles each epoch with torch's seeded generator.
template <typename LossFn>
void Fit(const std::vector<torch::Tensor>& params, std::int64_t rows, const FitOptions& opt,
         const EpochCallback& cb, LossFn loss_fn) {
  torch::optim::Adam adam(params, torch::optim::AdamOptions(opt.lr));
  const std::int64_t bs = std::min<std::int64_t>(opt.batch_size, rows);
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(rows, torch::kLong);
    Terms sums;
    int batches = 0;
    for (std::int64_t start = 0; start + bs <= rows; start += bs) {
      const torch::Tensor idx = perm.slice(0, start, start + bs);
      adam.zero_grad();
      Terms terms;
      torch::Tensor loss = loss_fn(idx, terms);
      loss.backward();
      adam.step();
      if (sums.empty())
        sums = terms;
      else
        for (std::size_t k = 0; k < terms.size(); ++k) sums[k].second += terms[k].second;
      ++batches;
    }
    for (auto& t : sums) t.second /= std::max(1, batches);
    if (cb) cb(epoch + 1, opt.epochs, sums);
  }
}

std::vector<torch::Tensor> Params(const Net& net) { return net.seq->parameters(); }

// The row and column indices of the strictly lower triangle of an n x n matrix, row by row.
void LowerTriangle(int n, std::vector<std::int64_t>* rows_v, std::vector<std::int64_t>* cols_v) {
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < i; ++j) {
      rows_v->push_back(i);
      cols_v->push_back(j);
    }
}

// Standardises the three networks' inputs to the uniform distribution on the box [lo_s, hi_s].
void ScaleInputsToBox(const torch::Tensor& lo_s, const torch::Tensor& hi_s,
                      const torch::Tensor& idx_t, Net* diag, Net* off, Net* lam) {
  for (Net* net : {diag, off, lam}) {
    net->in_mean = 0.5 * (lo_s + hi_s).index_select(1, idx_t);
    net->in_std = (0.5 * (hi_s - lo_s).index_select(1, idx_t) / std::sqrt(3.0)).clamp_min(1e-8);
  }
}

// What the neural CCM's evaluation reads: the dynamics, the options, the three networks and the
// fixed tensors (W's input indices, g's annihilator, the identity and L's index sets).
struct CcmProblem {
  const Dynamics* f;
  const NeuralCcmOptions* opt;
  Net* diag;
  Net* off;
  Net* lam;
  int n;
  int n_off;
  torch::Tensor idx_t, gp, eye, off_rows, off_cols, diag_ar;
};

// The lower-triangular L (B x n x n) from its diagonal d (B x n) and off-diagonal o entries.
torch::Tensor AssembleL(const CcmProblem& p, const torch::Tensor& d, const torch::Tensor& o) {
  const int n = p.n;
  const std::int64_t b = d.size(0);
  torch::Tensor l = torch::zeros({b, n, n}, torch::kFloat64);
  l.index_put_({torch::indexing::Slice(), p.diag_ar, p.diag_ar}, d);
  if (p.n_off > 0) l.index_put_({torch::indexing::Slice(), p.off_rows, p.off_cols}, o);
  return l;
}

// C1 and W for a batch of states X (B x n).
struct CcmEval {
  torch::Tensor c1_max, w, lambda;
};

// Evaluates C1's largest eigenvalue, W and lambda at a batch of states x (B x n).
CcmEval EvaluateCcm(const CcmProblem& p, const torch::Tensor& x) {
  const Dynamics& f = *p.f;
  const NeuralCcmOptions& opt = *p.opt;
  const int n = p.n;
  const torch::Tensor& idx_t = p.idx_t;
  // f(x) and df/dx by the runtime, row by row (frozen: no gradient flows into f).
  const Eigen::MatrixXd xs = ToEigen(x);
  Eigen::MatrixXd fxs(xs.rows(), n), jacs(xs.rows(), n * n);
  for (Eigen::Index b = 0; b < xs.rows(); ++b) {
    const Eigen::VectorXd xb = xs.row(b).transpose();
    fxs.row(b) = f.F(xb).transpose();
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> a = f.DfDx(xb);
    jacs.row(b) = Eigen::Map<const Eigen::RowVectorXd>(a.data(), n * n);
  }
  const torch::Tensor fx = ToTorch(fxs);
  const torch::Tensor jac = ToTorch(jacs).view({xs.rows(), n, n});  // jac[b][i][k] = df_i/dx_k
  const torch::Tensor s = x.index_select(1, idx_t);
  const torch::Tensor sdot = fx.index_select(1, idx_t);
  const auto [d, dd] = ForwardTangent(*p.diag, s, sdot);
  const auto [o, od] = ForwardTangent(*p.off, s, sdot);
  const torch::Tensor l = AssembleL(p, d, o), ldot = AssembleL(p, dd, od);
  const torch::Tensor w = torch::matmul(l, l.transpose(1, 2)) + opt.w_lb * p.eye;
  const torch::Tensor wdot =
      torch::matmul(ldot, l.transpose(1, 2)) + torch::matmul(l, ldot.transpose(1, 2));
  const torch::Tensor lambda = opt.lambda_fixed > 0.0
                                   ? torch::full({x.size(0)}, opt.lambda_fixed, torch::kFloat64)
                                   : opt.lambda_cap * torch::sigmoid(Forward(*p.lam, s)).squeeze(1);
  const torch::Tensor jw = torch::matmul(jac, w);
  const torch::Tensor inner = -wdot + jw + jw.transpose(1, 2) + 2.0 * lambda.view({-1, 1, 1}) * w;
  const torch::Tensor c1 = torch::matmul(torch::matmul(p.gp.t(), inner), p.gp);
  const torch::Tensor c1s = 0.5 * (c1 + c1.transpose(1, 2));
  return CcmEval{std::get<0>(torch::linalg::eigvalsh(c1s, "L").max(1)), w, lambda};
}

// One epoch of Adam over fresh uniform points of the box lo_s + span [0, 1]^n; returns the
// epoch's mean loss terms and C1's violation fraction.
Terms FitCcmEpoch(const CcmProblem& p, const torch::Tensor& lo_s, const torch::Tensor& span,
                  torch::optim::Adam* adam) {
  const NeuralCcmOptions& opt = *p.opt;
  const int n = p.n;
  Terms sums = {{"L1", 0.0}, {"L2", 0.0}, {"L3", 0.0}, {"viol", 0.0}};
  int batches = 0;
  for (int start = 0; start + opt.batch_size <= opt.points_per_epoch; start += opt.batch_size) {
    const torch::Tensor x = lo_s + span * torch::rand({opt.batch_size, n}, torch::kFloat64);
    adam->zero_grad();
    const CcmEval ev = EvaluateCcm(p, x);
    // L1 with the sign corrected (docs/method.md): penalise lambda_max(C1) above tau.
    const torch::Tensor l1 = opt.alpha1 * torch::exp(torch::clamp_min(ev.c1_max, opt.tau)).mean();
    const torch::Tensor eig_w = torch::linalg::eigvalsh(ev.w, "L");
    const torch::Tensor cond = eig_w.select(1, n - 1) / eig_w.select(1, 0);
    const torch::Tensor l2 = opt.alpha2 * torch::sqrt(cond).mean();
    const torch::Tensor l3 =
        opt.lambda_fixed > 0.0 ? torch::zeros({}, torch::kFloat64) : -opt.alpha3 * ev.lambda.min();
    const torch::Tensor loss = l1 + l2 + l3;
    loss.backward();
    adam->step();
    sums[0].second += l1.item<double>();
    sums[1].second += l2.item<double>();
    sums[2].second += l3.item<double>();
    sums[3].second += (ev.c1_max >= 0).to(torch::kFloat64).mean().item<double>();
    ++batches;
  }
  for (auto& t : sums) t.second /= std::max(1, batches);
  return sums;
}

}  // namespace

Mlp TrainMeanNetwork(const Eigen::MatrixXd& x, const Eigen::MatrixXd& target, const MlpSpec& spec,
                     const FitOptions& opt, const EpochCallback& cb) {
  Setup(opt.seed);
  const torch::Tensor xt = ToTorch(x), yt = ToTorch(target);
  Net net = BuildNet(static_cast<int>(x.cols()), static_cast<int>(target.cols()), spec,
                     Activation::kIdentity);
  SetInputScaling(net, xt);
  net.out_mean = yt.mean(0, true);
  net.out_std = yt.std(0, false, true).clamp_min(1e-8);
  const torch::Tensor yn = (yt - net.out_mean) / net.out_std;
  Fit(Params(net), x.rows(), opt, cb, [&](const torch::Tensor& idx, Terms& terms) {
    const torch::Tensor pred =
        net.seq->forward((xt.index_select(0, idx) - net.in_mean) / net.in_std);
    torch::Tensor loss = (pred - yn.index_select(0, idx)).pow(2).mean();
    terms = {{"mse", loss.item<double>()}};
    return loss;
  });
  Mlp mlp = Export(net);
  if (opt.reproduction_error) *opt.reproduction_error = ReproductionError(net, mlp, xt);
  return mlp;
}

Mlp TrainDisturbanceNetwork(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                            const Eigen::MatrixXd& abs_residual, const MlpSpec& spec,
                            double size_penalty, const FitOptions& opt, const EpochCallback& cb) {
  Setup(opt.seed);
  Eigen::MatrixXd xu(x.rows(), x.cols() + u.cols());
  xu << x, u;
  const torch::Tensor in = ToTorch(xu), r = ToTorch(abs_residual);
  const int n = static_cast<int>(abs_residual.cols());
  Net net = BuildNet(static_cast<int>(xu.cols()), n, spec, Activation::kSoftplus);
  SetInputScaling(net, in);
  // Per-component scale (mean |r_k|), floored so exact rows (|r| ~ 0) stay finite.
  const torch::Tensor scale = r.mean(0, true).clamp_min(1e-9);
  {
    // Start the output near the scale: bias = softplus^-1(scale) = log(expm1(scale)).
    torch::NoGradGuard guard;
    net.linears.back()->bias.copy_(torch::log(torch::expm1(scale.squeeze(0))));
    net.linears.back()->weight.mul_(0.01);
  }
  Fit(Params(net), x.rows(), opt, cb, [&](const torch::Tensor& idx, Terms& terms) {
    const torch::Tensor w = net.seq->forward((in.index_select(0, idx) - net.in_mean) / net.in_std);
    const torch::Tensor rb = r.index_select(0, idx);
    const torch::Tensor hinge = (torch::relu(rb - w) / scale).mean();
    const torch::Tensor size = (w / scale).mean() * size_penalty;
    terms = {{"hinge", hinge.item<double>()},
             {"size", size.item<double>()},
             {"cover", (rb <= w).all(1).to(torch::kFloat64).mean().item<double>()}};
    return hinge + size;
  });
  Mlp mlp = Export(net);
  if (opt.reproduction_error) *opt.reproduction_error = ReproductionError(net, mlp, in);
  return mlp;
}

NeuralCcmResult TrainNeuralCcm(const Dynamics& f, const Eigen::MatrixXd& g,
                               const std::vector<int>& input_indices,
                               const Eigen::VectorXd& x_lower, const Eigen::VectorXd& x_upper,
                               const NeuralCcmOptions& opt, const EpochCallback& cb) {
  Setup(opt.seed);
  const int n = static_cast<int>(g.rows());
  const int ns = static_cast<int>(input_indices.size());
  const int n_off = n * (n - 1) / 2;
  SAFED_CHECK(f.state_dim() == n, "TrainNeuralCcm: f and g sizes");

  Net diag = BuildNet(ns, n, opt.diag, Activation::kSoftplus);
  Net off = BuildNet(ns, n_off, opt.offdiag, Activation::kIdentity);
  Net lam = BuildNet(ns, 1, opt.lambda_net, Activation::kIdentity);
  const torch::Tensor lo_s = ToTorch(x_lower.transpose()), hi_s = ToTorch(x_upper.transpose());
  torch::Tensor idx_t =
      torch::tensor(std::vector<std::int64_t>(input_indices.begin(), input_indices.end()));
  ScaleInputsToBox(lo_s, hi_s, idx_t, &diag, &off, &lam);
  const torch::Tensor gp = ToTorch(AnnihilatorOfG(g));  // n x p
  const torch::Tensor eye = torch::eye(n, torch::kFloat64);
  std::vector<std::int64_t> rows_v, cols_v;
  LowerTriangle(n, &rows_v, &cols_v);
  const torch::Tensor off_rows = torch::tensor(rows_v), off_cols = torch::tensor(cols_v);
  const torch::Tensor diag_ar = torch::arange(n);
  const CcmProblem problem{&f,    &opt, &diag, &off,     &lam,     n,      n_off,
                           idx_t, gp,   eye,   off_rows, off_cols, diag_ar};

  std::vector<torch::Tensor> params;
  std::vector<Net*> trained = {&diag, &off};
  if (opt.lambda_fixed <= 0.0) trained.push_back(&lam);
  for (Net* net : trained)
    for (auto& p : net->seq->parameters()) params.push_back(p);
  torch::optim::Adam adam(params, torch::optim::AdamOptions(opt.lr));
  const torch::Tensor span = hi_s - lo_s;
  for (int epoch = 0; epoch < opt.epochs; ++epoch) {
    const Terms sums = FitCcmEpoch(problem, lo_s, span, &adam);
    if (cb) cb(epoch + 1, opt.epochs, sums);
  }
  NeuralCcmResult result{Export(diag), Export(off), 0.0};
  {
    // lambda: the minimum of lambda(x) over 10^4 fresh uniform points.
    torch::NoGradGuard guard;
    const torch::Tensor x = lo_s + span * torch::rand({10000, n}, torch::kFloat64);
    const torch::Tensor s = x.index_select(1, idx_t);
    result.lambda = opt.lambda_fixed > 0.0
                        ? opt.lambda_fixed
                        : (opt.lambda_cap * torch::sigmoid(Forward(lam, s))).min().item<double>();
  }
  return result;
}

Eigen::MatrixXd TorchForward(const Mlp& mlp, const Eigen::MatrixXd& x) {
  torch::set_num_threads(1);
  torch::NoGradGuard guard;
  torch::nn::Sequential seq;
  for (const DenseLayer& layer : mlp.layers()) {
    torch::nn::Linear lin(static_cast<int>(layer.weight.cols()),
                          static_cast<int>(layer.weight.rows()));
    lin->to(torch::kFloat64);
    lin->weight.copy_(ToTorch(layer.weight));
    lin->bias.copy_(ToTorch(layer.bias).squeeze(1));
    seq->push_back(lin);
    if (layer.activation == Activation::kReLU) seq->push_back(torch::nn::ReLU());
    if (layer.activation == Activation::kTanh) seq->push_back(torch::nn::Tanh());
    if (layer.activation == Activation::kSoftplus) seq->push_back(torch::nn::Softplus());
  }
  return ToEigen(seq->forward(ToTorch(x)));
}

}  // namespace safed::learn

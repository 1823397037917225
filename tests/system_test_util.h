// Test bundles name their system by a string: a built-in system's description when the name
// and size match one, otherwise a generic description of the model's size (states s0.., inputs
// i0.., boxes [-1e3, 1e3]).
#pragma once

#include <string>

#include "datasets/true_system.h"
#include "models/bundle.h"
#include "system/description.h"

namespace safed::testing {

inline SystemDescription DescriptionFor(const std::string& name, int nx, int nu) {
  for (const std::string& known : TrueSystemNames()) {
    if (known != name) continue;
    SystemDescription d = MakeTrueSystem(name)->description();
    if (d.state_dim() == nx && d.input_dim() == nu) return d;
  }
  SystemDescription d;
  d.name = name;
  for (int i = 0; i < nx; ++i) d.states.push_back({"s" + std::to_string(i), "1"});
  for (int i = 0; i < nu; ++i) d.inputs.push_back({"i" + std::to_string(i), "1"});
  d.data_domain = {Eigen::VectorXd::Constant(nx, -1e3), Eigen::VectorXd::Constant(nx, 1e3)};
  d.input_set = {Eigen::VectorXd::Constant(nu, -1e3), Eigen::VectorXd::Constant(nu, 1e3)};
  return d;
}

inline void WriteModelBundle(const std::string& dir, const std::string& system,
                             const Dynamics& dynamics, const DisturbanceBound& disturbance,
                             const Metric& metric, double lambda,
                             const nlohmann::json& provenance = nlohmann::json::object(),
                             DType dtype = DType::kF64, const nlohmann::json& domain = nullptr,
                             const BundleController& controller = {}) {
  safed::WriteModelBundle(dir, DescriptionFor(system, dynamics.state_dim(), dynamics.input_dim()),
                          dynamics, disturbance, metric, lambda, provenance, dtype, domain,
                          controller);
}

}  // namespace safed::testing

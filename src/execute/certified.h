// Loading a plan for execution under a certificate: what `safed execute` does before it runs,
// in this order, each refusal naming what failed:
//   1. the model bundle (models/bundle.h: every digest and dimension; InputError, exit 2);
//   2. the certificate through the validity gate for that exact bundle (planner/admission.h,
//      the path of `safed cert verify --model`): signature by a trusted key, format, the
//      sha256 of every loaded model file a subject and every subject loaded, validity window,
//      constants, confidence, system (CheckRefused "certificate invalid (<check>)", exit 3);
//   3. the plan (planner/plan.h ReadPlan: a malformed file is an InputError naming the file
//      and JSON path, exit 2);
//   4. the plan against the model and certificate (CheckRefused, exit 3): its system is the
//      model's, its model.json digest is the bundle's, and for a safed or unsafe plan the
//      certificate it names (file sha256) and its tube constants are the given certificate's;
//   5. the scenario, when given: its file digest is the one the plan names (CheckRefused) and
//      its system the plan's;
//   6. the true system: MakeTrueSystem(plan system) unless one is passed in (tests, synthetic
//      systems), whose name must then be the plan's.
// Whether the nominal trajectory lies in the certified domain is ExecutePlan's check.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "certificates/gate.h"
#include "certificates/keys.h"
#include "datasets/true_system.h"
#include "execute/execute.h"
#include "models/bundle.h"
#include "planner/admission.h"
#include "planner/plan.h"
#include "planner/scenario.h"

namespace safed::execute {

struct CertifiedInputs {
  std::string plan_path;
  std::string model_dir;
  std::string certificate_path;
  std::string scenario_path;  // optional ("": no obstacles, collisions not checked)
  std::vector<certificates::PublicKey> trusted_keys;
  std::int64_t now_unix_s = 0;  // when the certificate's validity window is checked
  double min_confidence = 0.0;
  std::optional<certificates::LedgerPolicy> ledger;  // the attempt ledger to require, if any
  JackalTerrain terrain = JackalTerrain::kMixed;     // the jackal's floor
};

class CertifiedExecution {
 public:
  // Loads and checks as above. `system`: the true system to simulate (null: by name).
  explicit CertifiedExecution(const CertifiedInputs& inputs,
                              std::unique_ptr<TrueSystem> system = nullptr);
  CertifiedExecution(const CertifiedExecution&) = delete;
  CertifiedExecution& operator=(const CertifiedExecution&) = delete;

  // The problem over the members below (valid while this object lives).
  ExecuteProblem Problem() const;
  // What was executed, for the rollouts file: plan, model, certificate, scenario digests.
  nlohmann::json Provenance() const;

  CertifiedInputs inputs;
  ModelBundle model;
  planner::AdmittedModel admitted;
  std::string plan_bytes;  // the plan file as read once: parsed and hashed from these bytes
  planner::Plan plan;
  std::string plan_sha256;
  std::optional<planner::Scenario> scenario;
  std::unique_ptr<TrueSystem> system;
  double eta0 = 0.0;  // the plan's (safed, unsafe), else the scenario's, else 0
};

}  // namespace safed::execute

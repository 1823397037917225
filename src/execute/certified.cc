#include "execute/certified.h"

#include <algorithm>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "planner/check.h"

namespace safed::execute {
namespace {

planner::AdmittedModel Admit(const ModelBundle& model, const CertifiedInputs& in) {
  if (in.trusted_keys.empty()) throw InputError("no trusted key", "--trust");
  return planner::AdmitCertificate(model, ReadFileBytes(in.certificate_path), in.certificate_path,
                                   in.trusted_keys, in.now_unix_s, in.min_confidence, in.ledger);
}

}  // namespace

CertifiedExecution::CertifiedExecution(const CertifiedInputs& in, std::unique_ptr<TrueSystem> sys)
    : inputs(in),
      model(LoadModelBundle(in.model_dir)),
      admitted(Admit(model, in)),
      plan_bytes(ReadFileBytes(in.plan_path)),
      plan(planner::PlanFromJsonText(plan_bytes, in.plan_path)),
      system(std::move(sys)) {
  plan_sha256 = Sha256Hex(plan_bytes);

  const std::string& where = in.plan_path;
  if (plan.system != model.system) {
    throw CheckRefused(
        "the plan is for system '" + plan.system + "', the model for '" + model.system + "'",
        where + ": field 'system'");
  }
  if (plan.model_sha256 != model.manifest_sha256) {
    throw CheckRefused("the plan was made with another model (model.json sha256 " +
                           plan.model_sha256 + ", the bundle's is " + model.manifest_sha256 + ")",
                       where + ": field 'model.sha256'");
  }
  if (plan.certificate && plan.certificate->sha256 != admitted.certificate.sha256) {
    throw CheckRefused("the plan was made under certificate '" + plan.certificate->certificate_id +
                           "' (sha256 " + plan.certificate->sha256 + "), not the given '" +
                           admitted.certificate.certificate_id + "'",
                       where + ": field 'certificate.sha256'");
  }
  if (plan.tube && !(*plan.tube == admitted.tube)) {
    throw CheckRefused("the plan's tube constants are not the certificate's",
                       where + ": field 'tube'");
  }
  if (!in.scenario_path.empty()) {
    scenario.emplace(planner::ReadScenario(in.scenario_path, model.nx, model.nu));
    if (scenario->sha256 != plan.scenario.sha256) {
      throw CheckRefused("the plan was made for scenario '" + plan.scenario.name + "' (sha256 " +
                             plan.scenario.sha256 + "), this file's sha256 is " + scenario->sha256,
                         in.scenario_path);
    }
    if (scenario->system != plan.system) {
      throw CheckRefused("the scenario is for system '" + scenario->system + "', the plan for '" +
                             plan.system + "'",
                         in.scenario_path + ": field 'system'");
    }
  }
  // A naive plan's runs are measured against the certified tube from the scenario's eta0
  // (1 for a stationary tube: its box).
  eta0 = plan.tube ? plan.eta0 : InitialEta(scenario ? scenario->eta0 : 0.0, admitted.tube);
  if (!system) {
    system = MakeSimulatorFor("execute", plan.system, where + ": field 'system'", in.terrain);
  } else if (system->name() != plan.system) {
    throw CheckRefused(
        "the true system is '" + system->name() + "', the plan is for '" + plan.system + "'",
        where + ": field 'system'");
  }
  // With the scenario, a safed or unsafe plan is re-verified from scratch by the planner's
  // independent checker (planner/check.h: dynamics, the tube against the certificate's
  // constants, tube ball in D_x, feedback ball in D_u, collisions) before anything runs.
  if (scenario && plan.tube) {
    planner::CheckInputs ci;
    ci.model = &model;
    ci.scenario = &*scenario;
    const Box u = system->input_set();
    ci.input_lower = u.lower;
    ci.input_upper = u.upper;
    ci.UseCertificate(admitted);
    planner::RefuseIfFailed(planner::CheckPlan(plan, ci, planner::CheckOptions()), where);
  }
}

ExecuteProblem CertifiedExecution::Problem() const {
  ExecuteProblem p;
  p.plan = &plan;
  p.model = &model;
  p.system = system.get();
  p.domain = &admitted.domain;
  p.tube = admitted.tube;
  p.eta0 = eta0;
  p.workspace = scenario ? &scenario->workspace : nullptr;
  return p;
}

nlohmann::json CertifiedExecution::Provenance() const {
  nlohmann::json j;
  j["plan"] = {{"file", inputs.plan_path},
               {"sha256", plan_sha256},
               {"planner", planner::PlannerKindName(plan.planner)},
               {"seed", std::to_string(plan.seed)}};
  j["model"] = {{"dir", inputs.model_dir}, {"sha256", model.manifest_sha256}};
  j["certificate"] = {{"file", inputs.certificate_path},
                      {"sha256", admitted.certificate.sha256},
                      {"id", admitted.certificate.certificate_id},
                      {"joint_confidence", admitted.joint_confidence},
                      {"signer_keyid", admitted.signer_keyid}};
  j["scenario"] = scenario ? nlohmann::json{{"file", inputs.scenario_path},
                                            {"name", scenario->name},
                                            {"sha256", scenario->sha256}}
                           : nlohmann::json(nullptr);
  j["true_system"] = system->name();
  if (system->has_terrain()) j["terrain"] = JackalTerrainName(inputs.terrain);
  return j;
}

}  // namespace safed::execute

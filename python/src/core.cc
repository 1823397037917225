// _safed_core: the C++ library's audit path for Python (safed.core wraps it; python/README.md).
// Bundles are loaded and evaluated by the same code as the CLI, and certify, verify, plan and
// plan check call the CLI's own command functions (cli/audit.h): the same numbers, to the bit.
// Every safed::InputError and safed::CheckRefused becomes safed.Error (a ValueError) with the
// message the CLI prints after "safed: error: ".
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include "cli/audit.h"
#include "common/error.h"
#include "models/bundle.h"
#include "system/description.h"

namespace py = pybind11;

namespace {

// nlohmann::json to Python through its text (exact: numbers are written round-trip).
py::object ToPython(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

void CheckSize(const Eigen::VectorXd& v, int n, const char* what) {
  if (v.size() != n) {
    throw safed::InputError(std::string(what) + " has " + std::to_string(v.size()) +
                                " entries, the model " + std::to_string(n),
                            "safed.core");
  }
}

// A loaded and verified bundle (models/bundle.h).
class Bundle {
 public:
  explicit Bundle(const std::string& dir) {
    py::gil_scoped_release release;  // reads and hashes every file
    b_ = std::make_shared<safed::ModelBundle>(safed::LoadModelBundle(dir));
  }
  const safed::ModelBundle& get() const { return *b_; }
  Eigen::VectorXd Dynamics(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    CheckSize(x, b_->nx, "x");
    CheckSize(u, b_->nu, "u");
    return b_->dynamics->Evaluate(x, u);
  }
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const {
    CheckSize(x, b_->nx, "x");
    return b_->dynamics->DfDx(x);
  }
  Eigen::VectorXd W(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    CheckSize(x, b_->nx, "x");
    CheckSize(u, b_->nu, "u");
    return b_->disturbance->Evaluate(x, u);
  }
  Eigen::MatrixXd DualMetric(const Eigen::VectorXd& x) const {
    CheckSize(x, b_->nx, "x");
    return b_->metric->W(x);
  }
  py::dict Info() const {
    py::dict d;
    d["dir"] = b_->dir;
    d["system"] = ToPython(safed::SystemDescriptionToJson(b_->description));
    d["nx"] = b_->nx;
    d["nu"] = b_->nu;
    d["lambda"] = b_->lambda;
    d["dynamics"] = b_->dynamics->kind();
    d["control_affine"] = b_->dynamics->control_affine();
    d["disturbance"] = b_->disturbance->kind();
    d["metric"] = b_->metric->kind();
    d["controller"] = safed::ControllerKindName(safed::ControllerKindOf(*b_));
    d["model_sha256"] = b_->manifest_sha256;
    d["files"] = b_->file_sha256;
    d["domain"] = ToPython(b_->domain);
    return d;
  }

 private:
  std::shared_ptr<const safed::ModelBundle> b_;  // shared: copies of a Bundle share one load
};

py::dict Certify(const std::string& model, const std::string& validation, const std::string& key,
                 const std::string& out, double confidence, std::uint64_t seed, int threads,
                 const std::vector<std::string>& plans, std::int64_t phi_batches,
                 double delta_u_radius, const std::string& report, int valid_days,
                 const std::string& issued_at, const std::string& ledger) {
  safed::cli::CertifyArgs a;
  a.model = model, a.validation = validation, a.key = key, a.out = out, a.report = report;
  a.confidence = confidence, a.seed = seed, a.threads = threads, a.plans = plans;
  a.phi_batches = phi_batches, a.delta_u_radius = delta_u_radius, a.valid_days = valid_days;
  a.issued_at = issued_at, a.ledger = ledger;
  safed::cli::CertifyOutcome o;
  {
    py::gil_scoped_release release;  // the sampling threads run without the interpreter
    o = safed::cli::CertifyAndSign(a);
  }
  py::dict d = ToPython(o.summary);
  d["certified"] = o.certified;
  d["certificate_id"] = o.certificate_id;
  d["brief_report"] = o.brief_report;
  if (o.ledger_entry) {
    d["ledger"] = py::dict(py::arg("index") = o.ledger_entry->index,
                           py::arg("attempt") = o.ledger_entry->attempt_number,
                           py::arg("familywise_confidence") = o.ledger_entry->familywise_confidence,
                           py::arg("chain_head") = o.ledger_entry->head);
  }
  return d;
}

py::object Verify(const std::string& cert, const std::vector<std::string>& trust,
                  const std::string& model, double min_confidence, const std::string& now,
                  const std::string& ledger, bool require_first_attempt,
                  double min_familywise_confidence) {
  safed::cli::VerifyArgs a;
  a.cert = cert, a.trust = trust, a.model_dir = model, a.min_confidence = min_confidence,
  a.now = now;
  a.ledger = {ledger, require_first_attempt, min_familywise_confidence};
  nlohmann::json j;
  {
    py::gil_scoped_release release;  // hashes the model folder
    j = safed::cli::VerifyCertificateFile(a);
  }
  return ToPython(j);
}

py::object Plan(const std::string& model, const std::string& scenario, const std::string& cert,
                const std::vector<std::string>& trust, const std::string& out,
                const std::string& planner, std::uint64_t seed, std::int64_t max_iterations,
                bool keep_tree, const std::string& now, double min_confidence) {
  if (max_iterations < 0) {
    throw safed::InputError(
        "max_iterations must be >= 0 (0: the scenario's), got " + std::to_string(max_iterations),
        "safed.core.plan");
  }
  safed::cli::PlanArgs a;
  a.common.model = model, a.common.scenario = scenario, a.common.cert = cert,
  a.common.trust = trust;
  a.common.now = now, a.common.min_confidence = min_confidence;
  a.out = out, a.planner = planner, a.seed = seed, a.max_iterations = max_iterations,
  a.no_tree = !keep_tree;
  nlohmann::json j;
  {
    py::gil_scoped_release release;
    j = safed::cli::PlanToFile(a);
  }
  return ToPython(j);
}

py::object CheckPlan(const std::string& plan, const std::string& model, const std::string& scenario,
                     const std::string& cert, const std::vector<std::string>& trust,
                     const std::string& now, double min_confidence, int refine) {
  safed::cli::CheckArgs a;
  a.plan = plan, a.refine = refine;
  a.common.model = model, a.common.scenario = scenario, a.common.cert = cert,
  a.common.trust = trust;
  a.common.now = now, a.common.min_confidence = min_confidence;
  nlohmann::json j;
  {
    py::gil_scoped_release release;  // re-integrates the plan at the finer resolution
    j = safed::cli::CheckPlanFile(a);
  }
  return ToPython(j);
}

}  // namespace

PYBIND11_MODULE(_safed_core, m) {
  m.doc() = "safed's C++ audit path (use safed.core)";
  // Errors are safed.Error, the package's ValueError: import it here (the package's __init__
  // does not import this module, so there is no cycle).
  // A leaked reference: a static py::object would be released after the interpreter ends.
  static PyObject* const error =
      py::object(py::module_::import("safed").attr("Error")).release().ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const safed::InputError& e) {
      PyErr_SetString(error, e.what());
    } catch (const safed::CheckRefused& e) {
      PyErr_SetString(error, e.what());
    }
  });
  py::class_<Bundle>(m, "Bundle")
      .def(py::init<const std::string&>(), py::arg("dir"))
      .def("info", &Bundle::Info)
      .def("dynamics", &Bundle::Dynamics, py::arg("x"), py::arg("u"))
      .def("dfdx", &Bundle::DfDx, py::arg("x"))
      .def("w", &Bundle::W, py::arg("x"), py::arg("u"))
      .def("dual_metric", &Bundle::DualMetric, py::arg("x"));
  m.def("certify", &Certify, py::arg("model"), py::arg("validation"), py::arg("key"),
        py::arg("out"), py::arg("confidence"), py::arg("seed"), py::arg("threads"),
        py::arg("plans"), py::arg("phi_batches"), py::arg("delta_u_radius"), py::arg("report"),
        py::arg("valid_days"), py::arg("issued_at"), py::arg("ledger"));
  m.def("verify_certificate", &Verify, py::arg("cert"), py::arg("trust"), py::arg("model"),
        py::arg("min_confidence"), py::arg("now"), py::arg("ledger"),
        py::arg("require_first_attempt"), py::arg("min_familywise_confidence"));
  m.def("plan", &Plan, py::arg("model"), py::arg("scenario"), py::arg("cert"), py::arg("trust"),
        py::arg("out"), py::arg("planner"), py::arg("seed"), py::arg("max_iterations"),
        py::arg("keep_tree"), py::arg("now"), py::arg("min_confidence"));
  m.def("check_plan", &CheckPlan, py::arg("plan"), py::arg("model"), py::arg("scenario"),
        py::arg("cert"), py::arg("trust"), py::arg("now"), py::arg("min_confidence"),
        py::arg("refine"));
  m.attr("certify_defaults") =
      py::dict(py::arg("confidence") = safed::cli::CertifyArgs{}.confidence,
               py::arg("phi_batches") = safed::cli::CertifyArgs{}.phi_batches,
               py::arg("delta_u_radius") = safed::cli::CertifyArgs{}.delta_u_radius);
}

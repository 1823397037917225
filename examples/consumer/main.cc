// A robot's use of safed, from the installed package only (no simulator, no statistics):
// admit the certificate of a model bundle through the gate, read a plan made with it, and
// track the plan with the bundle's controller while the runtime tube monitor watches every
// control step. The "robot" here is the model itself, pushed by a constant disturbance of
// --push (state units per second) on every state, so that a large push shows the monitor
// stopping the run when the state leaves the tube.
//
//   safed_consumer MODEL_DIR CERTIFICATE PUBLIC_KEY PLAN [--push P]
//
// Exit 0: the run stayed inside the tube; 4: the monitor stopped it; 2: bad input; 3: refused
// by the gate.
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <string>

#include <safed/certificates/keys.h>
#include <safed/common/error.h>
#include <safed/common/file_io.h>
#include <safed/controller/tube_monitor.h>
#include <safed/models/bundle.h>
#include <safed/planner/admission.h>
#include <safed/planner/plan.h>
#include <safed/version.h>

namespace {

int Run(int argc, char** argv) {
  if (argc != 5 && !(argc == 7 && std::string(argv[5]) == "--push")) {
    std::fprintf(stderr, "usage: %s MODEL_DIR CERTIFICATE PUBLIC_KEY PLAN [--push P]\n", argv[0]);
    return 2;
  }
  const double push = argc == 7 ? std::strtod(argv[6], nullptr) : 0.0;
  const safed::ModelBundle model = safed::LoadModelBundle(argv[1]);
  const std::string certificate = safed::ReadFileBytes(argv[2]);
  const safed::planner::AdmittedModel admitted = safed::planner::AdmitCertificate(
      model, certificate, argv[2], {safed::certificates::LoadPublicKey(argv[3])},
      static_cast<std::int64_t>(std::time(nullptr)), 0.95);
  const safed::planner::Plan plan = safed::planner::ReadPlan(argv[4]);
  if (!plan.certificate || plan.certificate->sha256 != admitted.certificate.sha256 || !plan.tube ||
      !(*plan.tube == admitted.tube)) {
    std::fprintf(stderr, "the plan was not made with this certificate\n");
    return 3;
  }
  std::printf("safed %s: certificate %s admitted (joint confidence %.4g)\n", SAFED_VERSION_STRING,
              admitted.certificate.certificate_id.c_str(), admitted.joint_confidence);

  safed::TubeMonitor monitor(model, safed::planner::MonitoredPlanOf(plan));
  const double dt = 0.01, end = plan.t_s.back();
  Eigen::VectorXd x = plan.x_star.row(0).transpose();
  double worst = 1.0;
  int steps = 0;
  for (double t = 0.0; t <= end + 1e-9; t = ++steps * dt) {
    const safed::TubeReading r = monitor.Check(t, x);
    worst = std::min(worst, r.margin);
    if (!r.inside) {
      std::printf("stopped at t = %.2f s: outside the tube (distance %.4g, bound %.4g)\n", t,
                  r.distance, r.eta);
      return 4;
    }
    // The robot: the model with the control held for dt and the push (Euler, 10 substeps).
    for (int k = 0; k < 10; ++k) {
      x += dt / 10 * (model.dynamics->Evaluate(x, r.u) + Eigen::VectorXd::Constant(x.size(), push));
    }
  }
  std::printf("tracked %d control steps inside the tube, smallest margin %.4g\n", steps, worst);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const safed::CheckRefused& e) {
    std::fprintf(stderr, "refused: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}

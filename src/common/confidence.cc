#include "common/confidence.h"

#include <cmath>
#include <string>

#include "common/error.h"

namespace safed {
namespace {
void CheckConfidence(double c, const std::string& where) {
  if (!(c > 0.0 && c <= 1.0)) {
    throw InputError("a confidence must be in (0, 1], got " + std::to_string(c), where);
  }
}
}  // namespace

double JointConfidence(const std::vector<double>& confidences, Composition composition) {
  if (confidences.empty()) throw InputError("no confidences to compose", "JointConfidence");
  double product = 1.0, sum_miss = 0.0;
  for (std::size_t i = 0; i < confidences.size(); ++i) {
    CheckConfidence(confidences[i], "confidence #" + std::to_string(i + 1));
    product *= confidences[i];
    sum_miss += 1.0 - confidences[i];
  }
  return composition == Composition::kIndependent ? product : std::max(0.0, 1.0 - sum_miss);
}

double PerBoundConfidence(double joint_confidence, int num_bounds, Composition composition) {
  CheckConfidence(joint_confidence, "joint confidence");
  if (num_bounds < 1) {
    throw InputError("the number of bounds must be >= 1, got " + std::to_string(num_bounds),
                     "PerBoundConfidence");
  }
  const double k = static_cast<double>(num_bounds);
  return composition == Composition::kIndependent ? std::pow(joint_confidence, 1.0 / k)
                                                  : 1.0 - (1.0 - joint_confidence) / k;
}

}  // namespace safed

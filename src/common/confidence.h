// Joint confidence of k psi-confidence bounds, and the inverse: the one composition of
// confidences (docs/method.md item 4; paper Section IV: psi^5 for the five constants). The
// certifier composes the five constants with it, the certificate reader checks a stated joint
// confidence with it, and the attempt ledger (certificates/ledger.h) composes attempts with it.
//   kIndependent (bounds from independent sample sets): psi_joint = prod_i psi_i;
//     inverse psi_each = psi_joint^(1/k).
//   kBonferroni (any dependence): psi_joint = 1 - sum_i (1 - psi_i) (clamped at 0);
//     inverse psi_each = 1 - (1 - psi_joint)/k.
// Inputs outside (0, 1] throw InputError naming the value. Pure, thread safe.
#pragma once

#include <vector>

namespace safed {

enum class Composition { kIndependent, kBonferroni };

double JointConfidence(const std::vector<double>& confidences, Composition composition);
double PerBoundConfidence(double joint_confidence, int num_bounds, Composition composition);

}  // namespace safed

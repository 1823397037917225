// The shipped scenarios (datasets/scenarios/*.json) planned with synthetic certified models of
// their systems (planner_test_util.h: quad10d's known nominal model; the crazyflie linearised
// at hover; the jackal's shipped learned dynamics with a w that grows on the rough patch), with
// certificates whose constants are chosen. Every SAFED plan must pass the independent checker;
// naive plans are checked and reported.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "planner/plan.h"
#include "planner/scenario.h"
#include "tests/planner/planner_test_util.h"

namespace safed::planner {
namespace {

using safed::testing::CertifiedProblem;
using safed::testing::FailedCheck;
using safed::testing::PlannerTestDir;

std::string ScenarioPath(const std::string& system) {
  return std::string(SAFED_SOURCE_DIR) + "/datasets/scenarios/" + system + ".json";
}
std::string ShippedBundle(const std::string& system) {
  return std::string(SAFED_SOURCE_DIR) + "/models/" + system;
}

struct Tally {
  int solved = 0, passed = 0, tube_failures = 0;
  double iterations = 0;
};

// Plans `seeds` times with `kind` and checks every plan with the certificate.
Tally PlanAndCheck(const CertifiedProblem& p, PlannerKind kind, int seeds, bool require_pass) {
  Tally t;
  for (int seed = 1; seed <= seeds; ++seed) {
    SCOPED_TRACE(std::string(PlannerKindName(kind)) + " seed " + std::to_string(seed));
    const PlanResult r = p.Run(kind, static_cast<std::uint64_t>(seed));
    t.iterations += static_cast<double>(r.summary.iterations);
    if (r.summary.status != PlanStatus::kSolved) {
      std::printf("%s seed %d: %s", PlannerKindName(kind), seed, r.summary.BriefReport().c_str());
      continue;
    }
    ++t.solved;
    const CheckReport c = p.Check(*r.plan);
    if (c.passed()) ++t.passed;
    if (FailedCheck(c, "collision_tube") || FailedCheck(c, "domain_tube") ||
        FailedCheck(c, "feedback_ball")) {
      ++t.tube_failures;
    }
    if (require_pass) {
      EXPECT_TRUE(c.passed()) << c.BriefReport();
    }
    EXPECT_FALSE(FailedCheck(c, "dynamics")) << c.BriefReport();
    EXPECT_FALSE(FailedCheck(c, "collision_nominal")) << c.BriefReport();
  }
  std::printf(
      "%s %s: solved %d of %d, passed the checker %d, tube failures %d, mean iterations %.0f\n",
      p.model.system.c_str(), PlannerKindName(kind), t.solved, seeds, t.passed, t.tube_failures,
      t.iterations / seeds);
  return t;
}

// Writes a synthetic bundle of `system`, certifies it with `constants` and plans its shipped
// scenario: SAFED for three seeds (each solved, each plan passing the checker), naive for three
// (checked and reported).
void ExpectSafedPlansPass(const std::string& system,
                          std::string (*write_bundle)(const std::string&),
                          const TubeConstants& constants) {
  const std::string dir = PlannerTestDir();
  write_bundle(dir + "/bundle");
  const CertifiedProblem p(dir, constants, "", ScenarioPath(system));
  EXPECT_EQ(PlanAndCheck(p, PlannerKind::kSafed, 3, true).solved, 3);
  PlanAndCheck(p, PlannerKind::kNaive, 3, false);
}

TEST(ShippedScenarios, Quad10dSafedPlansPassTheChecker) {
  ExpectSafedPlansPass("quad10d", safed::testing::WriteQuad10dBundle,
                       safed::testing::Quad10dConstants());
}

TEST(ShippedScenarios, CrazyflieSafedPlansPassTheChecker) {
  ExpectSafedPlansPass("crazyflie", safed::testing::WriteCrazyflieBundle,
                       safed::testing::CrazyflieConstants());
}

// The rough patch: its w makes the tube grow there, so SAFED's plans keep out of it (the
// issue's figure) while the naive planner's cross it. The same four seeds for both planners;
// fractions are means over the solved runs (at least two each). The tree's share of nodes in
// the patch is printed, not asserted: SAFED's tree does reach into the patch (its nodes there
// are dead ends), so only the plans avoid it.
TEST(ShippedScenarios, JackalSafedPlansAvoidTheRoughPatch) {
  const std::string dir = PlannerTestDir();
  safed::testing::WriteJackalBundle(dir + "/bundle", ShippedBundle("jackal"));
  const CertifiedProblem p(dir, safed::testing::JackalConstants(), "", ScenarioPath("jackal"));
  ASSERT_EQ(p.scenario.regions.size(), 1u);
  const DrawRegion& patch = p.scenario.regions[0];
  double nodes[2] = {0, 0}, length[2] = {0, 0};  // [safed, naive], summed over solved runs
  int solved[2] = {0, 0};
  const std::uint64_t seeds[] = {1, 2, 3, 4};
  for (int which = 0; which < 2; ++which) {
    const PlannerKind kind = which == 0 ? PlannerKind::kSafed : PlannerKind::kNaive;
    for (std::uint64_t seed : seeds) {
      SCOPED_TRACE(std::string(PlannerKindName(kind)) + " seed " + std::to_string(seed));
      const PlanResult r = p.Run(kind, seed);
      if (r.summary.status != PlanStatus::kSolved) {
        std::printf("jackal %s seed %d: %s\n", PlannerKindName(kind), static_cast<int>(seed),
                    r.summary.reason.c_str());
        continue;
      }
      ++solved[which];
      nodes[which] += FractionInRegion(p.scenario.workspace, patch, r.plan->tree->states);
      length[which] += PathFractionInRegion(p.scenario.workspace, patch, r.plan->x_star);
      const CheckReport c = p.Check(*r.plan);
      if (kind == PlannerKind::kSafed) {
        EXPECT_TRUE(c.passed()) << c.BriefReport();
      } else {
        EXPECT_FALSE(FailedCheck(c, "collision_nominal")) << c.BriefReport();
      }
      std::printf("jackal %s seed %d: %d iterations, %d edges, max eta %.4g; check: %s\n",
                  PlannerKindName(kind), static_cast<int>(seed),
                  static_cast<int>(r.summary.iterations), r.plan->num_edges(),
                  *std::max_element(r.plan->eta.begin(), r.plan->eta.end()),
                  c.passed() ? "passed" : ("failed " + c.failures.front().check).c_str());
    }
  }
  for (int which = 0; which < 2; ++which) {
    ASSERT_GE(solved[which], 2) << (which == 0 ? "safed" : "naive");
    nodes[which] /= solved[which];
    length[which] /= solved[which];
    std::printf(
        "jackal %s: %d of 4 seeds solved; the rough patch holds %.3f of the tree's "
        "nodes, %.3f of the plan's length (mean over the solved runs)\n",
        which == 0 ? "safed" : "naive", solved[which], nodes[which], length[which]);
  }
  EXPECT_LT(length[0], length[1]);
}

}  // namespace
}  // namespace safed::planner

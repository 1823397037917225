// Links safed::gate ALONE (what a planner or controller links): it must build and work with
// no signing code, and (checked by the ctest `gate_links_nothing_heavy` on this binary's
// shared-library dependencies) without Ceres, glog or libtorch.
#include <gtest/gtest.h>

#include "certificates/gate.h"
#include "certificates/rfc3339.h"

namespace safed::certificates {
namespace {

TEST(GateOnly, DeniesByDefault) {
  GatePolicy policy;  // nothing pinned, no time, no confidence: invalid policy
  GateVerdict v = CheckCertificate("{}", policy);
  EXPECT_EQ(v.status, GateStatus::kInvalid);
  EXPECT_STREQ(v.check_name(), "policy_invalid");
  policy.trusted_keys = {PublicKey{KeyIdOf(std::string(32, '\x01')), std::string(32, '\x01')}};
  policy.min_confidence = 0.5;
  policy.now_unix_s = ParseRfc3339Utc("2026-01-01T00:00:00Z", "t");
  v = CheckCertificate("{}", policy);
  EXPECT_STREQ(v.check_name(), "envelope_malformed");
  EXPECT_FALSE(v.valid());
}

}  // namespace
}  // namespace safed::certificates

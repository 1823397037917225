// Shared fixtures of the certificate tests: deterministic keys and a small valid certificate.
#pragma once

#include <cstdint>
#include <string>

#include "certificates/certificate.h"
#include "certificates/dsse.h"
#include "certificates/keys.h"
#include "certificates/signing.h"
#include "common/sha256.h"

namespace safed::certificates {

inline SecretKey TestKey() {  // RFC 8032 TEST 1's seed: deterministic signatures
  std::string seed;
  HexDecode("9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60", &seed);
  return SecretKey::FromSeed(seed);
}

inline SecretKey OtherKey() {
  std::string seed;
  HexDecode("4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb", &seed);
  return SecretKey::FromSeed(seed);
}

// A small certificate: a 1-state, 1-input box domain, four EVT constants and one exact.
inline Certificate SampleCertificate() {
  Certificate c;
  c.certificate_id = "test-0001";
  c.serial = 1;
  c.issuer = "safed test";
  c.tool_version = "safed 0.1.0";
  c.issued_at = "2026-01-01T00:00:00Z";
  c.not_before = "2026-01-01T00:00:00Z";
  c.expires_at = "2027-01-01T00:00:00Z";
  c.system = "toy1d";
  c.validation_data = {"v.csv", Sha256Hex("v"), 1000};
  c.domain.spec = {{"kind", "box"}};
  c.domain.box = DomainBox{{-1}, {1}, {-2}, {2}};
  c.lambda = 0.5;
  c.delta_u_radius = 0.05;
  const double values[] = {0.01, -0.1, 2.0, 0.3, 0.8};
  double joint = 1;
  for (ConstantId id : kAllConstants) {
    ConstantBound& k = c.constant(id);
    k.value = values[static_cast<int>(id)];
    k.sense = RequiredSense(id);
    if (id == ConstantId::kLambdaMinM) {
      k.method = kMethodExact;
      k.confidence = 1;
    } else {
      k.method = "evt-gev-endpoint";
      k.confidence = 0.99;
      k.sample_plan = SamplePlan{1000, 50, 20, "uniform on D"};
      k.gev = GevParameters{0.9, 0.1, -0.5};
      k.gof_p_value = 0.4;
      k.seed = 7 + static_cast<std::uint64_t>(id);
    }
    joint *= k.confidence;
  }
  c.joint_confidence = {joint, JointComposition::kProduct, "psi^4 (four EVT constants)"};
  c.seed = 42;
  return c;
}

}  // namespace safed::certificates

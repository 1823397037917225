// The certificate gate in front of the planner: a safed or unsafe plan is made
// only with a model whose certificate passes the validity gate (certificates/gate.h) for the
// exact bundle being loaded. The path is the one `safed cert verify --model DIR` takes, with
// the digests of the bytes the planner loaded (model.json and every file it lists, from
// LoadModelBundle) instead of a fresh directory walk, and model_files_complete = true: every
// subject must be a loaded file and every loaded file a subject.
//
// What planning takes from an admitted certificate: the tube constants (the certificate's
// lambda and its five constants: phi, L_Thetaw, delta_u, lambda_min_M; C1bar < 0 is checked by
// the gate) and the trusted domain D from its domain spec (signed, and the bundle's own
// "domain" as `safed certify` wrote it). The certificate's system must be the bundle's.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "certificates/gate.h"
#include "certificates/keys.h"
#include "controller/tube.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "planner/plan.h"

namespace safed::planner {

struct AdmittedModel {
  TubeConstants tube;
  TrustedDomain domain;
  PlanCertificateRef certificate;  // sha256 of the certificate file, its certificateId
  double joint_confidence = 0.0;
  std::string signer_keyid;
  std::string expires_at;
};

// Runs the gate (now_unix_s: the time to check the validity window at; min_confidence: the
// required joint confidence). Throws CheckRefused("certificate invalid (<check>): <message>",
// certificate_path) naming the failed gate check (or "system" for a certificate of another
// system, "domain" for a certified domain that cannot be read), and InputError for an invalid
// policy (no trusted key, confidence outside [0, 1]). `ledger`, when given, is the attempt
// ledger the certificate must be recorded in (certificates/gate.h LedgerPolicy).
AdmittedModel AdmitCertificate(const ModelBundle& model, const std::string& certificate_bytes,
                               const std::string& certificate_path,
                               const std::vector<certificates::PublicKey>& trusted_keys,
                               std::int64_t now_unix_s, double min_confidence,
                               const std::optional<certificates::LedgerPolicy>& ledger = {});

// D = D_x x D_u from a domain spec {"x": REGION, "u": REGION} (domain/domain.h JSON): the
// certificate's domain.spec or a bundle's model.json "domain". Throws InputError naming `where`.
TrustedDomain DomainFromSpec(const nlohmann::json& spec, const std::string& where);

// The bundle's own domain (model.json "domain"), for the naive planner, which has no
// certificate. Throws InputError when the bundle names none.
TrustedDomain BundleDomain(const ModelBundle& model);

}  // namespace safed::planner

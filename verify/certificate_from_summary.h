// From a certification verdict to a signed certificate (the certificate
// format of certificates/certificate.h): what `safed certify` and `safed experiment` both do
// after verify/certify.h Certify() returns kCertified. Moved out of src/cli/certify_commands.cc
// so that the experiment (src/experiment) issues certificates by the same code.
//
//   BundleSubjects          the certificate's subjects: every file of the bundle folder, taken
//                           now and checked to be exactly the loaded bundle (model.json and the
//                           files it lists, same digests), so the certificate vouches for the
//                           bytes that were certified.
//   CertificateFromSummary  the predicate: validity window, validation data, domain (spec, and
//                           the box when D is one), lambda, the five constants (an "exact"
//                           constant has no sample plan, GEV, p-value or seed), the joint
//                           confidence as a product, the seed, the ledger record when
//                           given, and a content-derived id.
// Never builds a certificate from a summary that is not kCertified (SAFED_CHECK): a refused
// model gets no certificate.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "certificates/certificate.h"
#include "certificates/signing.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "verify/certify.h"

namespace safed {

struct CertificateIssueOptions {
  std::string validation_name;    // the validation file's name (no folder)
  std::string validation_sha256;  // of its bytes
  std::int64_t issued_at_unix_s = 0;
  int valid_days = 30;       // in [1, 36500]
  std::uint64_t seed = 1;    // the certification seed (CertifyOptions::seed)
  std::string tool_version;  // "safed 0.1.0"
  // The attempt's line in an attempt ledger (certificates/ledger.h), when one is kept.
  std::optional<certificates::LedgerRecord> ledger;
  bool IsValid(std::string* error) const;
};

// Throws InputError naming `dir` when a file of the folder is not part of the loaded bundle, or
// a bundle file vanished or changed since it was loaded.
std::vector<certificates::Subject> BundleSubjects(const ModelBundle& model, const std::string& dir);

// The certificate (not yet signed; sign with certificates::SignCertificate and the same
// subjects). `key` names the issuer. Throws InputError for invalid options.
certificates::Certificate CertificateFromSummary(const ModelBundle& model,
                                                 const TrustedDomain& domain,
                                                 const CertifySummary& summary,
                                                 const std::vector<certificates::Subject>& subjects,
                                                 const CertificateIssueOptions& options,
                                                 const certificates::SecretKey& key);

}  // namespace safed

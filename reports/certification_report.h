// The certification report: a self-contained HTML page (no network) with inline SVG, rendered
// from the certification results JSON (verify/certify.h, CertifySummaryToJson) and a
// provenance object. Sections: verdict and reasons; the constants table; for every EVT fit a
// probability plot, a quantile plot and a histogram of the batch maxima with the fitted GEV
// density and the certified bound; the Lipschitz baseline; provenance (digests, seeds,
// versions, sample plans).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace safed::reports {

// `provenance`: {"system", "model_dir", "model_sha256", "files": {name: sha256},
// "validation": {"path", "sha256"}, "seed", "confidence", "tool_version",
// "certificate_sha256" (optional)}.
std::string RenderCertificationReport(const nlohmann::json& results,
                                      const nlohmann::json& provenance);

}  // namespace safed::reports

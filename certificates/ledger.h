// The attempt ledger: an append-only, hash-chained record of every certification attempt, so
// that trying seeds or validation draws until one certifies cannot pass unseen
// (docs/formats.md, "Attempt ledger"; docs/method.md, "Attempts and family-wise confidence").
//
// A ledger file is JSON lines: line i (from 1) is the RFC 8785 canonical form of
//
//   {"format": "safed-ledger/1", "index": i, "previous": <chain head before it>,
//    "modelDigest": <ModelDigest of the bundle>, "attempt": k, "time": <RFC 3339 UTC>,
//    "seed": "<decimal>", "validationSha256": <hex>, "jointConfidence": c_i,
//    "familywiseConfidence": f_k, "verdict": "certified" | "refused"}
//
// followed by "\n". The chain head after a line is the sha256 (hex) of its bytes without the
// newline; before the first line it is 64 zeros. `attempt` counts the lines on the same model
// digest up to this one, and the family-wise confidence composes their joint confidences by
// Bonferroni (common/confidence.h): f_k = 1 - sum_{j <= k} (1 - c_j), clamped at 0. The chance
// that any of the k attempts stated a bound that does not hold is at most 1 - f_k, whichever of
// them is used.
//
// ParseLedger checks every line: its format, that it is its own canonical form, its index, the
// chain (an edited, removed or reordered line breaks it), the attempt count and the family-wise
// confidence. What it cannot show: attempts recorded in another (or a fresh) ledger file, and
// lines removed from the end (a certificate's chain head that is no longer in the file shows
// that its own line went).
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace safed::certificates {

inline constexpr char kLedgerFormat[] = "safed-ledger/1";
inline constexpr char kLedgerGenesis[] =
    "0000000000000000000000000000000000000000000000000000000000000000";

enum class AttemptVerdict { kCertified, kRefused };  // "certified" / "refused"
const char* AttemptVerdictName(AttemptVerdict verdict);

// What the certifier records of one attempt.
struct LedgerAttempt {
  std::string model_digest;       // ModelDigest of the bundle's manifest
  std::string time;               // RFC 3339 UTC
  std::uint64_t seed = 0;         // the certify seed
  std::string validation_sha256;  // of the validation data's bytes
  double joint_confidence = 0;    // the attempt's joint confidence, in (0, 1]
  AttemptVerdict verdict = AttemptVerdict::kRefused;
};

// One line of the ledger.
struct LedgerEntry {
  LedgerAttempt attempt;
  std::int64_t index = 0;            // from 1
  std::string previous;              // chain head before this line
  std::int64_t attempt_number = 0;   // attempts on this model digest, this one included
  double familywise_confidence = 0;  // Bonferroni over those attempts
  std::string line;                  // the canonical bytes (no newline)
  std::string head;                  // sha256 hex of `line`: the chain head after it
};

class Ledger {
 public:
  const std::vector<LedgerEntry>& entries() const { return entries_; }
  // The chain head after the last line (kLedgerGenesis when empty).
  std::string Head() const;
  // The line whose chain head is `head`, or nullptr.
  const LedgerEntry* Find(std::string_view head) const;
  // The line `attempt` would become if appended now.
  LedgerEntry Next(const LedgerAttempt& attempt) const;
  // Appends a line that Next gave (ParseLedger checks that each line is what Next gives).
  void Push(LedgerEntry entry);

 private:
  std::vector<LedgerEntry> entries_;
  std::map<std::string, std::vector<double>> joints_by_model_;  // joint confidences, in order
};

// The digest of what a bundle's manifest (model.json) says the model is, without its
// free-text provenance: sha256 hex of the RFC 8785 form of the manifest with the member
// "provenance" removed. The networks and the metric enter through the file digests it lists.
std::string ModelDigest(const nlohmann::json& manifest);

// Reads the bytes of a ledger file; throws InputError "<where>: line N: ..." for any line that
// does not hold (see the top of this file). Empty bytes are an empty ledger.
Ledger ParseLedger(std::string_view bytes, const std::string& where);

// The bytes of the ledger file at `path`, read under a shared lock (so that an append under
// way is not seen half written); "" when the file does not exist. InputError naming `path`.
std::string ReadLedgerBytes(const std::string& path);

// The ledger at `path` (an empty ledger when the file does not exist).
Ledger ReadLedgerFile(const std::string& path);

// Appends `attempt` to the ledger file at `path` (created when missing) under an exclusive
// lock: reads and checks the whole file, writes the new line and fsyncs it. Throws InputError
// naming `path` when the file cannot be read or written or does not hold; a write or sync that
// fails is undone (the file cut back to its old size), so nothing is appended then.
LedgerEntry AppendToLedger(const std::string& path, const LedgerAttempt& attempt);

}  // namespace safed::certificates

#include "certificates/ledger.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "certificates/canonical_json.h"
#include "certificates/gate.h"
#include "certificates/rfc3339.h"
#include "common/confidence.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "common/strict_json.h"

namespace safed::certificates {
namespace {

// The whole file behind `fd` from its start into *bytes; false (errno set) on a read error.
bool ReadWhole(int fd, std::string* bytes) {
  char buffer[65536];
  for (off_t offset = 0;;) {
    const ssize_t n = ::pread(fd, buffer, sizeof buffer, offset);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return false;
    if (n == 0) return true;
    bytes->append(buffer, static_cast<std::size_t>(n));
    offset += n;
  }
}

nlohmann::json EntryJson(const LedgerEntry& e) {
  const LedgerAttempt& a = e.attempt;
  return {{"format", kLedgerFormat},
          {"index", e.index},
          {"previous", e.previous},
          {"modelDigest", a.model_digest},
          {"attempt", e.attempt_number},
          {"time", a.time},
          {"seed", std::to_string(a.seed)},
          {"validationSha256", a.validation_sha256},
          {"jointConfidence", a.joint_confidence},
          {"familywiseConfidence", e.familywise_confidence},
          {"verdict", AttemptVerdictName(a.verdict)}};
}

// The members of one line, each checked for its type and format (not yet for the chain).
LedgerEntry ReadEntry(const std::string& line, const std::string& where) {
  const nlohmann::json value = ParseStrictJsonOrThrow(line, where);
  strict::StrictObject o(value, where, "");
  LedgerEntry e;
  const std::string format = o.String("format");
  if (format != kLedgerFormat) {
    o.Fail("format", "is '" + PrintableText(format) + "', not '" + kLedgerFormat + "'");
  }
  e.index = o.Integer("index");
  e.previous = o.String("previous");
  e.attempt.model_digest = o.String("modelDigest");
  e.attempt_number = o.Integer("attempt");
  e.attempt.time = o.String("time");
  e.attempt.seed = o.Uint64String("seed");
  e.attempt.validation_sha256 = o.String("validationSha256");
  e.attempt.joint_confidence = o.Number("jointConfidence");
  e.familywise_confidence = o.Number("familywiseConfidence");
  const std::string verdict = o.String("verdict");
  if (verdict == "certified") {
    e.attempt.verdict = AttemptVerdict::kCertified;
  } else if (verdict != "refused") {
    o.Fail("verdict", "is '" + PrintableText(verdict) + "', neither 'certified' nor 'refused'");
  }
  o.Finish();
  for (const auto& [key, digest] : {std::pair{"previous", &e.previous},
                                    {"modelDigest", &e.attempt.model_digest},
                                    {"validationSha256", &e.attempt.validation_sha256}}) {
    if (!IsSha256Hex(*digest)) o.Fail(key, "is not a sha256 digest (64 lowercase hex digits)");
  }
  std::int64_t unused = 0;
  if (!TryParseRfc3339Utc(e.attempt.time, &unused)) o.Fail("time", "is not RFC 3339 UTC");
  if (!(e.attempt.joint_confidence > 0 && e.attempt.joint_confidence <= 1)) {
    o.Fail("jointConfidence", "is not in (0, 1]");
  }
  if (Canonicalize(value, where) != line) {
    throw InputError("the line is not its own RFC 8785 canonical form", where);
  }
  e.line = line;
  e.head = Sha256Hex(line);
  return e;
}

}  // namespace

const char* AttemptVerdictName(AttemptVerdict verdict) {
  return verdict == AttemptVerdict::kCertified ? "certified" : "refused";
}

std::string Ledger::Head() const {
  return entries_.empty() ? kLedgerGenesis : entries_.back().head;
}

const LedgerEntry* Ledger::Find(std::string_view head) const {
  for (const LedgerEntry& e : entries_) {
    if (e.head == head) return &e;
  }
  return nullptr;
}

void Ledger::Push(LedgerEntry entry) {
  joints_by_model_[entry.attempt.model_digest].push_back(entry.attempt.joint_confidence);
  entries_.push_back(std::move(entry));
}

LedgerEntry Ledger::Next(const LedgerAttempt& attempt) const {
  LedgerEntry e;
  e.attempt = attempt;
  e.index = static_cast<std::int64_t>(entries_.size()) + 1;
  e.previous = Head();
  const auto earlier = joints_by_model_.find(attempt.model_digest);
  std::vector<double> joints;
  if (earlier != joints_by_model_.end()) joints = earlier->second;
  joints.push_back(attempt.joint_confidence);
  e.attempt_number = static_cast<std::int64_t>(joints.size());
  e.familywise_confidence = safed::JointConfidence(joints, Composition::kBonferroni);
  e.line = Canonicalize(EntryJson(e), "ledger line");
  e.head = Sha256Hex(e.line);
  return e;
}

std::string ModelDigest(const nlohmann::json& manifest) {
  if (!manifest.is_object()) throw InputError("is not a JSON object", "model manifest");
  nlohmann::json copy = manifest;
  copy.erase("provenance");
  return Sha256Hex(Canonicalize(copy, "model manifest"));
}

Ledger ParseLedger(std::string_view bytes, const std::string& where) {
  Ledger ledger;
  std::size_t start = 0;
  while (start < bytes.size()) {
    const std::string line_where = where + ": line " + std::to_string(ledger.entries().size() + 1);
    const std::size_t end = bytes.find('\n', start);
    if (end == std::string_view::npos) {
      throw InputError("has no final newline: the ledger was cut while it was written", line_where);
    }
    const LedgerEntry e = ReadEntry(std::string(bytes.substr(start, end - start)), line_where);
    // The line as it should be, given the lines before it: any difference is an edit, a
    // removal or a reordering.
    const LedgerEntry expected = ledger.Next(e.attempt);
    if (e.index != expected.index) {
      throw InputError("index " + std::to_string(e.index) + " where " +
                           std::to_string(expected.index) + " was due (a line removed or moved)",
                       line_where);
    }
    if (e.previous != expected.previous) {
      throw InputError("previous " + e.previous + " is not the chain head " + expected.previous +
                           " of the line before (that line was edited, removed or moved)",
                       line_where);
    }
    if (e.attempt_number != expected.attempt_number ||
        e.familywise_confidence != expected.familywise_confidence) {
      throw InputError("attempt " + std::to_string(e.attempt_number) + " with family-wise " +
                           "confidence " + FormatDouble(e.familywise_confidence) +
                           " where the lines before give attempt " +
                           std::to_string(expected.attempt_number) + " and " +
                           FormatDouble(expected.familywise_confidence),
                       line_where);
    }
    ledger.Push(e);
    start = end + 1;
  }
  return ledger;
}

std::string ReadLedgerBytes(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 && errno == ENOENT) return "";
  if (fd < 0)
    throw InputError(std::string("the ledger cannot be opened: ") + std::strerror(errno), path);
  std::string bytes;
  const bool ok = ::flock(fd, LOCK_SH) == 0 && ReadWhole(fd, &bytes);
  const int error = errno;
  ::close(fd);
  if (!ok)
    throw InputError(std::string("the ledger cannot be read: ") + std::strerror(error), path);
  return bytes;
}

Ledger ReadLedgerFile(const std::string& path) { return ParseLedger(ReadLedgerBytes(path), path); }

namespace {

// An open file descriptor holding an exclusive lock, released and closed on destruction.
class LockedFile {
 public:
  explicit LockedFile(const std::string& path)
      : path_(path), fd_(::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644)) {
    if (fd_ < 0) Fail("cannot be opened for appending");
    if (::flock(fd_, LOCK_EX) != 0) {
      const int error = errno;
      ::close(fd_);
      errno = error;
      Fail("cannot be locked");
    }
  }
  ~LockedFile() { ::close(fd_); }  // closing releases the lock
  LockedFile(const LockedFile&) = delete;
  LockedFile& operator=(const LockedFile&) = delete;

  std::string ReadAll() const {
    std::string bytes;
    if (!ReadWhole(fd_, &bytes)) Fail("cannot be read");
    return bytes;
  }

  // Appends `bytes` and syncs them; on any failure the file is cut back to its old size, so a
  // failed append leaves the ledger as it was (and the caller's attempt unrecorded).
  void AppendAndSync(const std::string& bytes) const {
    struct stat st;
    if (::fstat(fd_, &st) != 0) Fail("cannot be examined");
    for (std::size_t done = 0; done < bytes.size();) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        if (n == 0) errno = EIO;
        Restore(st.st_size, "cannot be written");
      }
      done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd_) != 0) Restore(st.st_size, "cannot be synced to disk");
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError("the ledger " + what + ": " + std::strerror(errno), path_);
  }
  [[noreturn]] void Restore(off_t size, const std::string& what) const {
    const int error = errno;
    const bool cut = ::ftruncate(fd_, size) == 0 && ::fsync(fd_) == 0;
    errno = error;
    Fail(what + (cut ? " (the ledger was left as it was)" : " (and could not be cut back)"));
  }
  std::string path_;
  int fd_;
};

}  // namespace

LedgerEntry AppendToLedger(const std::string& path, const LedgerAttempt& attempt) {
  const LockedFile file(path);
  const Ledger ledger = ParseLedger(file.ReadAll(), path);
  const LedgerEntry entry = ledger.Next(attempt);
  // Check what is written as strictly as what is read.
  ReadEntry(entry.line, path + ": new line");
  file.AppendAndSync(entry.line + "\n");
  return entry;
}

}  // namespace safed::certificates

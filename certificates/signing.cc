#include "certificates/signing.h"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <set>

#include "certificates/canonical_json.h"
#include "certificates/dsse.h"
#include "certificates/gate.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"

namespace safed::certificates {
namespace {

// A std::string whose contents are wiped when it goes out of scope.
struct WipedString {
  std::string s;
  ~WipedString() {
    if (!s.empty()) sodium_memzero(s.data(), s.size());
  }
};

}  // namespace

SecretKey SecretKey::FromSeed(std::string_view seed) {
  EnsureSodium();
  SAFED_CHECK(seed.size() == crypto_sign_SEEDBYTES, "Ed25519 seed must be 32 bytes");
  SecretKey key;
  unsigned char pk[crypto_sign_PUBLICKEYBYTES];
  crypto_sign_seed_keypair(pk, key.secret_.data(),
                           reinterpret_cast<const unsigned char*>(seed.data()));
  key.public_key_ = PublicKeyFromBytes(std::string_view(reinterpret_cast<char*>(pk), sizeof(pk)));
  return key;
}

SecretKey SecretKey::Generate() {
  EnsureSodium();
  WipedString seed;
  seed.s.assign(crypto_sign_SEEDBYTES, '\0');
  randombytes_buf(seed.s.data(), seed.s.size());
  return FromSeed(seed.s);
}

SecretKey::SecretKey(SecretKey&& other) noexcept
    : secret_(other.secret_), public_key_(std::move(other.public_key_)) {
  sodium_memzero(other.secret_.data(), other.secret_.size());
}

SecretKey& SecretKey::operator=(SecretKey&& other) noexcept {
  if (this != &other) {
    secret_ = other.secret_;
    public_key_ = std::move(other.public_key_);
    sodium_memzero(other.secret_.data(), other.secret_.size());
  }
  return *this;
}

SecretKey::~SecretKey() { sodium_memzero(secret_.data(), secret_.size()); }

std::string SecretKey::Sign(std::string_view message) const {
  std::string sig(crypto_sign_BYTES, '\0');
  crypto_sign_detached(reinterpret_cast<unsigned char*>(sig.data()), nullptr,
                       reinterpret_cast<const unsigned char*>(message.data()), message.size(),
                       secret_.data());
  return sig;
}

std::string SecretKey::SerializeSecret() const {
  WipedString seed_hex;
  seed_hex.s = HexEncode(
      std::string_view(reinterpret_cast<const char*>(secret_.data()), crypto_sign_SEEDBYTES));
  nlohmann::json j = {{"type", kSecretKeyType}, {"keyid", public_key_.keyid}, {"seed", seed_hex.s}};
  std::string out = Canonicalize(j, "secret key") + "\n";
  // Wipe the copy inside the json value too.
  auto& stored = j["seed"].get_ref<std::string&>();
  sodium_memzero(stored.data(), stored.size());
  return out;
}

void WriteSecretKeyFile(const std::string& path, const SecretKey& key) {
  if (path.empty()) throw InputError("empty secret key path", "<output>");
  WipedString text;
  text.s = key.SerializeSecret();
  // Created 0600 from the start (the umask can only narrow it); O_EXCL: never replace a key,
  // never follow a planted symbolic link.
  const int fd =
      ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, S_IRUSR | S_IWUSR);
  if (fd < 0) {
    throw InputError(std::string("cannot create secret key file (") + std::strerror(errno) +
                         (errno == EEXIST ? "; will not replace an existing key" : "") + ")",
                     path);
  }
  auto fail = [&](const std::string& reason) {
    ::close(fd);
    ::unlink(path.c_str());
    throw InputError("cannot write secret key file (" + reason + ")", path);
  };
  if (::fchmod(fd, S_IRUSR | S_IWUSR) != 0) fail(std::strerror(errno));
  const char* data = text.s.data();
  size_t left = text.s.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail(std::strerror(errno));
    }
    data += n;
    left -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) fail(std::strerror(errno));
  if (::close(fd) != 0) {
    ::unlink(path.c_str());
    throw InputError(std::string("cannot write secret key file (") + std::strerror(errno) + ")",
                     path);
  }
}

PublicKey GenerateKeyFiles(const std::string& prefix) {
  if (prefix.empty()) throw InputError("empty key prefix", "--out");
  const std::string key_path = prefix + ".key", pub_path = prefix + ".pub";
  struct stat st;
  if (::lstat(pub_path.c_str(), &st) == 0) {
    throw InputError("public key file exists; will not replace it", pub_path);
  }
  CheckWritablePath(pub_path);
  const SecretKey key = SecretKey::Generate();
  WriteSecretKeyFile(key_path, key);
  try {
    WriteFileAtomic(pub_path, SerializePublicKey(key.public_key()));
  } catch (...) {
    ::unlink(key_path.c_str());
    throw;
  }
  return key.public_key();
}

SecretKey LoadSecretKey(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) {
    throw InputError(std::string("cannot read secret key file (") + std::strerror(errno) + ")",
                     path);
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InputError("secret key is not a regular file", path);
  }
  if ((st.st_mode & (S_IRWXG | S_IRWXO)) != 0) {
    ::close(fd);
    char mode[8];
    std::snprintf(mode, sizeof(mode), "%04o", static_cast<unsigned>(st.st_mode & 07777));
    throw InputError(std::string("secret key file is accessible by group or others (mode ") + mode +
                         "); chmod 600 it",
                     path);
  }
  WipedString text;
  char buf[512];
  while (true) {
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      ::close(fd);
      throw InputError(std::string("cannot read secret key file (") + std::strerror(errno) + ")",
                       path);
    }
    if (n == 0) break;
    text.s.append(buf, static_cast<size_t>(n));
    if (text.s.size() > 4096) {
      ::close(fd);
      throw InputError("secret key file larger than 4096 bytes", path);
    }
  }
  sodium_memzero(buf, sizeof(buf));
  ::close(fd);
  nlohmann::json j = ParseStrictJsonOrThrow(text.s, path);
  auto wipe_json = [&j]() {
    if (j.is_object() && j.contains("seed") && j["seed"].is_string()) {
      auto& s = j["seed"].get_ref<std::string&>();
      sodium_memzero(s.data(), s.size());
    }
  };
  try {
    if (!j.is_object()) throw InputError("secret key file is not a JSON object", path);
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() != "type" && it.key() != "keyid" && it.key() != "seed") {
        throw InputError("unknown member '" + it.key() + "' in secret key file", path);
      }
    }
    for (const char* key : {"type", "keyid", "seed"}) {
      if (!j.contains(key) || !j[key].is_string()) {
        throw InputError(std::string("member '") + key + "' missing or not a string", path);
      }
    }
    if (j["type"].get<std::string>() != kSecretKeyType) {
      throw InputError("type is not '" + std::string(kSecretKeyType) + "'", path);
    }
    WipedString seed;
    if (!HexDecode(j["seed"].get_ref<const std::string&>(), &seed.s) ||
        seed.s.size() != kEd25519SeedBytes) {
      throw InputError("'seed' is not 64 lowercase hex digits", path);
    }
    SecretKey key = SecretKey::FromSeed(seed.s);
    if (j["keyid"].get<std::string>() != key.public_key().keyid) {
      throw InputError("'keyid' does not match the key (" + key.public_key().keyid + ")", path);
    }
    wipe_json();
    return key;
  } catch (...) {
    wipe_json();
    throw;
  }
}

std::string SignEnvelope(std::string_view payload_type, std::string_view payload,
                         const SecretKey& key) {
  DsseEnvelope envelope;
  envelope.payload_type = std::string(payload_type);
  envelope.payload = std::string(payload);
  envelope.signatures.push_back({key.public_key().keyid, key.Sign(Pae(payload_type, payload))});
  return SerializeEnvelope(envelope);
}

std::string SignCertificate(const Certificate& certificate, std::vector<Subject> subjects,
                            const SecretKey& key) {
  if (subjects.empty()) throw InputError("no subjects (model files) to certify", "subjects");
  std::sort(subjects.begin(), subjects.end(),
            [](const Subject& a, const Subject& b) { return a.name < b.name; });
  for (size_t i = 0; i < subjects.size(); ++i) {
    if (!IsValidSubjectName(subjects[i].name)) {
      throw InputError("subject name '" + subjects[i].name + "' is not a relative path",
                       "subjects");
    }
    if (i > 0 && subjects[i].name == subjects[i - 1].name) {
      throw InputError("subject '" + subjects[i].name + "' listed twice", "subjects");
    }
  }
  const ValueCheck values = ValidateCertificateValues(certificate);
  if (!values.ok()) throw InputError("will not sign: " + values.message, "certificate");
  Statement statement{std::move(subjects), certificate};
  const std::string payload = CanonicalStatementBytes(statement);
  // Self-check: what we sign must read back strictly (formats, times, digests, seeds).
  StatementFromJson(ParseStrictJsonOrThrow(payload, "statement"), "statement");
  return SignEnvelope(kPayloadType, payload, key);
}

std::string MakeCertificateId(const Certificate& certificate, std::vector<Subject> subjects) {
  std::sort(subjects.begin(), subjects.end(),
            [](const Subject& a, const Subject& b) { return a.name < b.name; });
  Statement statement{std::move(subjects), certificate};
  statement.certificate.certificate_id.clear();
  return "safed-" + Sha256Hex(CanonicalStatementBytes(statement)).substr(0, 32);
}

std::string IssueCertificate(const Certificate& certificate, const std::string& model_dir,
                             const SecretKey& key) {
  std::vector<Subject> subjects;
  for (const ModelFileDigest& f : ModelDirectoryDigests(model_dir)) {
    subjects.push_back({f.name, f.sha256});
  }
  if (subjects.empty()) throw InputError("model bundle has no files", model_dir);
  return SignCertificate(certificate, std::move(subjects), key);
}

}  // namespace safed::certificates

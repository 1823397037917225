// Issuing certificates (library safed::certificates): Ed25519 secret keys, DSSE signing and
// the certificate issue that `safed key generate` and `safed certify` use.
//
// Secret key file PREFIX.key: one JSON object (RFC 8785 form, one trailing newline)
//   {"keyid":"<sha256 of the public key, hex>","seed":"<32-byte Ed25519 seed, hex>",
//    "type":"safed-ed25519-secret-key/v1"}
// created with mode 0600 by open(O_CREAT | O_EXCL | O_NOFOLLOW, 0600) -- never through a
// temporary file of wider mode, never over an existing file -- and refused on loading when
// group or others may read or write it (as ssh does). The seed is never printed; in memory it
// is wiped (sodium_memzero) when the SecretKey is destroyed.
//
// Signing is deterministic (Ed25519, RFC 8032) and the payload canonical (RFC 8785), so
// signing the same certificate and subjects with the same key gives identical bytes.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "certificates/certificate.h"
#include "certificates/keys.h"

namespace safed::certificates {

inline constexpr char kSecretKeyType[] = "safed-ed25519-secret-key/v1";

class SecretKey {
 public:
  // From a 32-byte RFC 8032 seed (the "SECRET KEY" of its test vectors).
  static SecretKey FromSeed(std::string_view seed);
  // A fresh key from libsodium's CSPRNG.
  static SecretKey Generate();

  SecretKey(SecretKey&& other) noexcept;
  SecretKey& operator=(SecretKey&& other) noexcept;
  SecretKey(const SecretKey&) = delete;
  SecretKey& operator=(const SecretKey&) = delete;
  ~SecretKey();

  const PublicKey& public_key() const { return public_key_; }
  // Ed25519 signature (64 bytes) of `message` (RFC 8032 section 5.1.6).
  std::string Sign(std::string_view message) const;
  // The secret key file's text (contains the seed: write it only with WriteSecretKeyFile).
  std::string SerializeSecret() const;

 private:
  SecretKey() = default;
  std::array<unsigned char, 64> secret_{};  // libsodium layout: seed || public key
  PublicKey public_key_;
};

// Creates PREFIX.key (mode 0600, O_EXCL) and PREFIX.pub for a fresh key; refuses to replace
// either file. Returns the public key. Throws InputError naming the path.
PublicKey GenerateKeyFiles(const std::string& prefix);

// Writes a secret key file exactly as GenerateKeyFiles does (0600, O_EXCL).
void WriteSecretKeyFile(const std::string& path, const SecretKey& key);

// Reads PREFIX.key strictly (members, type, hex, keyid = sha256 of the derived public key) and
// refuses a file that group or others can access. Throws InputError naming the path.
SecretKey LoadSecretKey(const std::string& path);

// A DSSE envelope (certificates/dsse.h) with one signature by `key` over
// PAE(payload_type, payload), serialised canonically.
std::string SignEnvelope(std::string_view payload_type, std::string_view payload,
                         const SecretKey& key);

// The certificate file's bytes: the statement (subjects sorted by name, canonical JSON) in a
// signed envelope. Refuses (InputError) subjects that are empty, repeated, badly named or
// digested, a certificate whose values fail ValidateCertificateValues, or one that would not
// read back strictly.
std::string SignCertificate(const Certificate& certificate, std::vector<Subject> subjects,
                            const SecretKey& key);

// A content-derived certificate id for issuers that have none: "safed-" followed by the first
// 32 hex digits of the sha256 of the canonical statement (subjects sorted by name) with
// certificateId set to "". Re-issuing the same content gives the same id.
std::string MakeCertificateId(const Certificate& certificate, std::vector<Subject> subjects);

// SignCertificate with the subjects = every regular file of the model bundle `model_dir`
// (ModelDirectoryDigests, certificates/gate.h).
std::string IssueCertificate(const Certificate& certificate, const std::string& model_dir,
                             const SecretKey& key);

}  // namespace safed::certificates

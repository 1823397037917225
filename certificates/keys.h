// Ed25519 public keys as files: PREFIX.pub holds one JSON object (RFC 8785 canonical form,
// one trailing newline):
//   {"keyid":"<sha256 of the 32 public key bytes, hex>","publicKey":"<32 bytes, hex>",
//    "type":"safed-ed25519-public-key/v1"}
// Reading is strict: exactly these members, the exact type, lowercase hex of the right
// lengths, and a keyid that is the sha256 of the key (a mismatch means a tampered or
// hand-edited file). The secret half lives in certificates/signing.h (safed::certificates),
// so that the gate library contains no secret-key code. Thread-safe.
#pragma once

#include <string>
#include <string_view>

namespace safed::certificates {

inline constexpr char kPublicKeyType[] = "safed-ed25519-public-key/v1";

struct PublicKey {
  std::string keyid;  // sha256 hex of `bytes`
  std::string bytes;  // 32 raw bytes
};

// sha256 hex of the raw public key bytes.
std::string KeyIdOf(std::string_view public_key_bytes);

// Requires 32 bytes; fills the keyid.
PublicKey PublicKeyFromBytes(std::string_view public_key_bytes);

std::string SerializePublicKey(const PublicKey& key);

// Throws InputError naming `where` and the offending member.
PublicKey ParsePublicKey(std::string_view text, const std::string& where);

// Reads and parses a PREFIX.pub file; throws InputError naming the path.
PublicKey LoadPublicKey(const std::string& path);

}  // namespace safed::certificates

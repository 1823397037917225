// DSSE v1 (Dead Simple Signing Envelope, github.com/secure-systems-lab/dsse, protocol.md and
// envelope.md) with Ed25519 (RFC 8032, via libsodium), and the byte encodings it needs.
//
//   PAE(type, body) = "DSSEv1" SP LEN(type) SP type SP LEN(body) SP body
// where LEN is the byte length in ASCII decimal without leading zeros, and SP is one space.
// The signature covers PAE(UTF8(payloadType), payload bytes), never the envelope text.
//
// The JSON envelope here is {"payload": base64, "payloadType": string,
// "signatures": [{"keyid": string, "sig": base64}]}. Departures from envelope.md, all in the
// strict direction (deny by default):
//  - base64 is the standard alphabet with padding only (RFC 4648 section 4), decoded
//    strictly: no whitespace, no URL-safe alphabet, no non-zero pad bits, i.e. the text must
//    be exactly the canonical encoding of the bytes it decodes to. (envelope.md allows either
//    alphabet; accepting both would let two different envelope texts carry the same signed
//    bytes, which the exhaustive byte-flip test rules out.)
//  - unknown members are refused (envelope.md says to ignore them); duplicate members too.
//  - `keyid` is optional (unset == empty, as envelope.md says) and only a hint.
//  - 1 to kMaxSignatures signatures, each exactly 64 bytes.
// Thread-safe (no state beyond libsodium's one-time initialisation).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace safed::certificates {

inline constexpr size_t kEd25519PublicKeyBytes = 32;
inline constexpr size_t kEd25519SeedBytes = 32;
inline constexpr size_t kEd25519SignatureBytes = 64;
inline constexpr size_t kMaxSignatures = 8;

// Initialises libsodium once (aborts if it cannot).
void EnsureSodium();

// Base64, RFC 4648 section 4 (standard alphabet, '=' padding), via libsodium.
std::string Base64Encode(std::string_view bytes);
// True and the bytes when `text` is exactly the canonical padded standard-alphabet encoding
// of some byte string; false otherwise (whitespace, URL-safe characters, missing or extra
// padding, non-zero pad bits).
bool Base64DecodeStrict(std::string_view text, std::string* bytes);

// Lowercase hex; HexDecode accepts lowercase only (so the text is canonical too).
std::string HexEncode(std::string_view bytes);
bool HexDecode(std::string_view hex, std::string* bytes);

// DSSE v1 pre-authentication encoding.
std::string Pae(std::string_view payload_type, std::string_view payload);

// Ed25519 verification (RFC 8032 section 5.1.7, libsodium crypto_sign_verify_detached).
// False when the sizes are wrong or the signature does not verify.
bool Ed25519Verify(std::string_view public_key, std::string_view message,
                   std::string_view signature);

struct DsseSignature {
  std::string keyid;  // hint only; may be empty
  std::string sig;    // raw signature bytes (64)
};

struct DsseEnvelope {
  std::string payload_type;
  std::string payload;  // the decoded (signed) bytes
  std::vector<DsseSignature> signatures;
};

// RFC 8785 canonical JSON of the envelope followed by one "\n".
std::string SerializeEnvelope(const DsseEnvelope& envelope);

// Strict parse of an envelope (see the departures above). False and a message naming the
// offending member on any refusal; never throws for bad input.
bool ParseEnvelope(std::string_view bytes, DsseEnvelope* envelope, std::string* error);

}  // namespace safed::certificates

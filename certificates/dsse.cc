#include "certificates/dsse.h"

#include <sodium.h>

#include <cstdlib>

#include "certificates/canonical_json.h"
#include "common/error.h"

namespace safed::certificates {

void EnsureSodium() {
  static const int status = sodium_init();
  SAFED_CHECK(status >= 0, "libsodium could not be initialised");
}

std::string Base64Encode(std::string_view bytes) {
  const size_t size = sodium_base64_ENCODED_LEN(bytes.size(), sodium_base64_VARIANT_ORIGINAL);
  std::string out(size, '\0');
  sodium_bin2base64(out.data(), out.size(), reinterpret_cast<const unsigned char*>(bytes.data()),
                    bytes.size(), sodium_base64_VARIANT_ORIGINAL);
  out.resize(size - 1);  // drop the terminating NUL
  return out;
}

bool Base64DecodeStrict(std::string_view text, std::string* bytes) {
  if (text.size() % 4 != 0) return false;
  std::string out(text.size() / 4 * 3, '\0');
  size_t len = 0;
  const char* end = nullptr;
  if (sodium_base642bin(reinterpret_cast<unsigned char*>(out.data()), out.size(), text.data(),
                        text.size(), /*ignore=*/nullptr, &len, &end,
                        sodium_base64_VARIANT_ORIGINAL) != 0) {
    return false;
  }
  if (end != text.data() + text.size()) return false;
  out.resize(len);
  // Canonical: the text must be exactly what encoding the bytes gives (rules out any
  // alternative spelling of the same bytes).
  if (Base64Encode(out) != text) return false;
  *bytes = std::move(out);
  return true;
}

std::string HexEncode(std::string_view bytes) {
  static const char kHex[] = "0123456789abcdef";
  std::string out(2 * bytes.size(), '0');
  for (size_t i = 0; i < bytes.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(bytes[i]);
    out[2 * i] = kHex[c >> 4];
    out[2 * i + 1] = kHex[c & 0xF];
  }
  return out;
}

bool HexDecode(std::string_view hex, std::string* bytes) {
  if (hex.size() % 2 != 0) return false;
  auto nibble = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
  };
  std::string out(hex.size() / 2, '\0');
  for (size_t i = 0; i < out.size(); ++i) {
    const int hi = nibble(hex[2 * i]), lo = nibble(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return false;
    out[i] = static_cast<char>(hi << 4 | lo);
  }
  *bytes = std::move(out);
  return true;
}

std::string Pae(std::string_view payload_type, std::string_view payload) {
  std::string out = "DSSEv1 ";
  out += std::to_string(payload_type.size());
  out += ' ';
  out += payload_type;
  out += ' ';
  out += std::to_string(payload.size());
  out += ' ';
  out += payload;
  return out;
}

bool Ed25519Verify(std::string_view public_key, std::string_view message,
                   std::string_view signature) {
  EnsureSodium();
  if (public_key.size() != crypto_sign_PUBLICKEYBYTES || signature.size() != crypto_sign_BYTES) {
    return false;
  }
  return crypto_sign_verify_detached(
             reinterpret_cast<const unsigned char*>(signature.data()),
             reinterpret_cast<const unsigned char*>(message.data()), message.size(),
             reinterpret_cast<const unsigned char*>(public_key.data())) == 0;
}

std::string SerializeEnvelope(const DsseEnvelope& envelope) {
  nlohmann::json j;
  j["payloadType"] = envelope.payload_type;
  j["payload"] = Base64Encode(envelope.payload);
  j["signatures"] = nlohmann::json::array();
  for (const auto& s : envelope.signatures) {
    j["signatures"].push_back({{"keyid", s.keyid}, {"sig", Base64Encode(s.sig)}});
  }
  return Canonicalize(j, "DSSE envelope") + "\n";
}

bool ParseEnvelope(std::string_view bytes, DsseEnvelope* envelope, std::string* error) {
  StrictJsonResult parsed = ParseStrictJson(bytes);
  if (!parsed.ok()) {
    *error = "envelope: " + parsed.message;
    return false;
  }
  const nlohmann::json& j = parsed.value;
  if (!j.is_object()) {
    *error = "envelope: not a JSON object";
    return false;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() != "payload" && it.key() != "payloadType" && it.key() != "signatures") {
      *error = "envelope: unknown member '" + it.key() + "'";
      return false;
    }
  }
  for (const char* key : {"payload", "payloadType"}) {
    if (!j.contains(key) || !j[key].is_string()) {
      *error = std::string("envelope: member '") + key + "' missing or not a string";
      return false;
    }
  }
  DsseEnvelope out;
  out.payload_type = j["payloadType"].get<std::string>();
  if (!Base64DecodeStrict(j["payload"].get<std::string>(), &out.payload)) {
    *error = "envelope: 'payload' is not canonical padded standard base64";
    return false;
  }
  if (!j.contains("signatures") || !j["signatures"].is_array() || j["signatures"].empty() ||
      j["signatures"].size() > kMaxSignatures) {
    *error = "envelope: 'signatures' must be an array of 1 to " + std::to_string(kMaxSignatures) +
             " signatures";
    return false;
  }
  for (size_t i = 0; i < j["signatures"].size(); ++i) {
    const auto& s = j["signatures"][i];
    const std::string where = "envelope: signatures[" + std::to_string(i) + "]";
    if (!s.is_object()) {
      *error = where + " is not an object";
      return false;
    }
    for (auto it = s.begin(); it != s.end(); ++it) {
      if (it.key() != "keyid" && it.key() != "sig") {
        *error = where + ": unknown member '" + it.key() + "'";
        return false;
      }
    }
    DsseSignature sig;
    if (s.contains("keyid")) {
      if (!s["keyid"].is_string()) {
        *error = where + ": 'keyid' is not a string";
        return false;
      }
      sig.keyid = s["keyid"].get<std::string>();
    }
    if (!s.contains("sig") || !s["sig"].is_string() ||
        !Base64DecodeStrict(s["sig"].get<std::string>(), &sig.sig) ||
        sig.sig.size() != kEd25519SignatureBytes) {
      *error = where + ": 'sig' missing or not the canonical base64 of 64 bytes";
      return false;
    }
    out.signatures.push_back(std::move(sig));
  }
  *envelope = std::move(out);
  return true;
}

}  // namespace safed::certificates

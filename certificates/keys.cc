#include "certificates/keys.h"

#include "certificates/canonical_json.h"
#include "certificates/dsse.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"

namespace safed::certificates {

std::string KeyIdOf(std::string_view public_key_bytes) { return Sha256Hex(public_key_bytes); }

PublicKey PublicKeyFromBytes(std::string_view public_key_bytes) {
  SAFED_CHECK(public_key_bytes.size() == kEd25519PublicKeyBytes, "public key must be 32 bytes");
  return PublicKey{KeyIdOf(public_key_bytes), std::string(public_key_bytes)};
}

std::string SerializePublicKey(const PublicKey& key) {
  const nlohmann::json j = {
      {"type", kPublicKeyType}, {"keyid", key.keyid}, {"publicKey", HexEncode(key.bytes)}};
  return Canonicalize(j, "public key") + "\n";
}

PublicKey ParsePublicKey(std::string_view text, const std::string& where) {
  const nlohmann::json j = ParseStrictJsonOrThrow(text, where);
  if (!j.is_object()) throw InputError("public key file is not a JSON object", where);
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() != "type" && it.key() != "keyid" && it.key() != "publicKey") {
      throw InputError("unknown member '" + it.key() + "' in public key file", where);
    }
  }
  for (const char* key : {"type", "keyid", "publicKey"}) {
    if (!j.contains(key) || !j[key].is_string()) {
      throw InputError(std::string("member '") + key + "' missing or not a string", where);
    }
  }
  if (j["type"].get<std::string>() != kPublicKeyType) {
    throw InputError("type '" + j["type"].get<std::string>() + "' is not '" + kPublicKeyType +
                         "' (a secret key file, or another tool's key?)",
                     where);
  }
  std::string bytes;
  if (!HexDecode(j["publicKey"].get<std::string>(), &bytes) ||
      bytes.size() != kEd25519PublicKeyBytes) {
    throw InputError("'publicKey' is not 64 lowercase hex digits", where);
  }
  PublicKey key = PublicKeyFromBytes(bytes);
  if (j["keyid"].get<std::string>() != key.keyid) {
    throw InputError("'keyid' " + j["keyid"].get<std::string>() +
                         " is not the sha256 of the public key (" + key.keyid + ")",
                     where);
  }
  return key;
}

PublicKey LoadPublicKey(const std::string& path) {
  const std::string text = ReadFileBytes(path);
  if (text.size() > 4096) throw InputError("public key file larger than 4096 bytes", path);
  return ParsePublicKey(text, path);
}

}  // namespace safed::certificates

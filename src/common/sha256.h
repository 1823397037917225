// SHA-256 digests (FIPS 180-4) via libsodium's crypto_hash_sha256, as lowercase hex.
#pragma once

#include <string>
#include <string_view>

namespace safed {

std::string Sha256Hex(std::string_view bytes);

// True when `text` is a digest as Sha256Hex writes it: 64 lowercase hex digits.
bool IsSha256Hex(std::string_view text);

// Digest of a whole file; throws InputError naming the path if it cannot be read.
std::string Sha256HexOfFile(const std::string& path);

}  // namespace safed

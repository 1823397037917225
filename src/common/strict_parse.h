// The one strict JSON parse every file safed reads goes through.
//
// ParseStrictJson() reads bytes into a JSON value and refuses what nlohmann's parser alone
// accepts silently: duplicate object member names (nlohmann keeps the last one; RFC 8785
// section 3.1 and I-JSON, RFC 7493 section 2.3, forbid them) and nesting deeper than
// kMaxJsonDepth. nlohmann itself refuses invalid UTF-8, lone surrogates, NaN/Infinity tokens,
// numbers that overflow a double, and trailing bytes after the value. A NUL byte anywhere is
// refused (nlohmann's lexer would stop at it and ignore the rest).
// Thread-safe (no state).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace safed {

inline constexpr int kMaxJsonDepth = 64;

// Why ParseStrictJson refused its input.
enum class StrictJsonError {
  kNone,
  kSyntax,        // not JSON (including trailing bytes, a NUL byte)
  kNonFinite,     // a NaN/Infinity token or a number that overflows a double
  kDuplicateKey,  // an object names the same member twice
  kTooDeep,       // nesting deeper than kMaxJsonDepth
};

struct StrictJsonResult {
  StrictJsonError error = StrictJsonError::kNone;
  std::string message;  // what and where (byte offset, member name); empty when ok
  nlohmann::json value;
  bool ok() const { return error == StrictJsonError::kNone; }
};

// Parses `bytes` strictly (see above). Never throws for bad input.
StrictJsonResult ParseStrictJson(std::string_view bytes);

// ParseStrictJson that throws InputError(message, where) on any refusal.
nlohmann::json ParseStrictJsonOrThrow(std::string_view bytes, const std::string& where);

}  // namespace safed

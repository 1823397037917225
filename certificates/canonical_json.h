// Canonical JSON (RFC 8785, "JSON Canonicalization Scheme", JCS) and a strict JSON reader.
//
// Canonicalize() writes a JSON value the way RFC 8785 section 3.2 prescribes:
//  - no insignificant whitespace;
//  - object members sorted by their names compared as arrays of UTF-16 code units
//    (section 3.2.3; this differs from UTF-8 byte order for names that mix characters above
//    U+FFFF with characters in U+E000..U+FFFF);
//  - strings (section 3.2.2.2): '"' and '\' escaped as \" and \\, U+0008/9/A/C/D as
//    \b \t \n \f \r, every other control character below U+0020 as \u00xx (lowercase hex),
//    everything else written as its UTF-8 bytes, unescaped;
//  - numbers (section 3.2.2.3) in the layout of ECMAScript Number.prototype.toString (ES6,
//    ECMA-262 section 7.1.12.1): the shortest digits that round-trip (here from
//    std::to_chars), plain notation for decimal exponents in [-6, 21), otherwise
//    "d.ddde+XX"/"d.ddde-XX"; -0 is written "0".
// Contract: throws InputError for values outside the I-JSON/JCS data model: NaN or infinite
// numbers, integers that a double cannot represent exactly (|n| > 2^53 and not a double),
// strings or names that are not valid UTF-8. `where` names the caller's context in messages.
// Thread-safe (no state).
//
// ParseStrictJson() reads bytes into a JSON value and refuses what nlohmann's parser alone
// accepts silently: duplicate object member names (nlohmann keeps the last one; RFC 8785
// section 3.1 and I-JSON, RFC 7493 section 2.3, forbid them) and nesting deeper than
// kMaxJsonDepth. nlohmann itself refuses invalid UTF-8, lone surrogates, NaN/Infinity tokens,
// numbers that overflow a double, and trailing bytes after the value.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace safed::certificates {

inline constexpr int kMaxJsonDepth = 64;

// RFC 8785 serialisation of `value`. Throws InputError(problem, where).
std::string Canonicalize(const nlohmann::json& value, const std::string& where = "<json>");

// The ES6 Number.prototype.toString layout of a finite double (RFC 8785 section 3.2.2.3).
// Throws InputError for NaN and infinities.
std::string FormatEs6Number(double value, const std::string& where = "<json>");

// Why ParseStrictJson refused its input.
enum class StrictJsonError {
  kNone,
  kSyntax,        // not JSON (including NaN/Infinity tokens, overflow, trailing bytes)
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

}  // namespace safed::certificates

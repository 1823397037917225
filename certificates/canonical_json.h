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
// The strict JSON reader (ParseStrictJson, duplicate members refused) is common/strict_parse.h;
// its names are visible here as safed::certificates::ParseStrictJson and so on.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "common/strict_parse.h"

namespace safed::certificates {

using safed::kMaxJsonDepth;
using safed::ParseStrictJson;
using safed::ParseStrictJsonOrThrow;
using safed::StrictJsonError;
using safed::StrictJsonResult;

// RFC 8785 serialisation of `value`. Throws InputError(problem, where).
std::string Canonicalize(const nlohmann::json& value, const std::string& where = "<json>");

// The ES6 Number.prototype.toString layout of a finite double (RFC 8785 section 3.2.2.3).
// Throws InputError for NaN and infinities.
std::string FormatEs6Number(double value, const std::string& where = "<json>");

}  // namespace safed::certificates

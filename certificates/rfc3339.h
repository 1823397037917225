// RFC 3339 timestamps restricted to one spelling: "YYYY-MM-DDTHH:MM:SSZ" (UTC, upper-case 'T'
// and 'Z', no fractional seconds, no offsets, no leap second 60). One spelling per instant
// keeps certificates canonical. Times are seconds since 1970-01-01T00:00:00Z (proleptic
// Gregorian calendar, years 0001..9999). Thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace safed::certificates {

// True and the instant when `text` is such a timestamp with a valid date and time.
bool TryParseRfc3339Utc(std::string_view text, std::int64_t* unix_s);

// Throws InputError("not an RFC 3339 UTC time 'YYYY-MM-DDTHH:MM:SSZ': '<text>'", where).
std::int64_t ParseRfc3339Utc(std::string_view text, const std::string& where);

// The canonical spelling; requires an instant within years 0001..9999.
std::string FormatRfc3339Utc(std::int64_t unix_s);

}  // namespace safed::certificates

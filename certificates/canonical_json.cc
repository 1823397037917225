#include "certificates/canonical_json.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <set>
#include <vector>

#include "common/error.h"

namespace safed::certificates {
namespace {

using nlohmann::json;

// Decodes UTF-8 into code points; false on any ill-formed sequence (overlong, surrogate,
// above U+10FFFF, truncated).
bool DecodeUtf8(std::string_view s, std::vector<char32_t>* out) {
  out->clear();
  size_t i = 0;
  while (i < s.size()) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    char32_t cp;
    int extra;
    if (c < 0x80) {
      cp = c;
      extra = 0;
    } else if (c >= 0xC2 && c <= 0xDF) {
      cp = c & 0x1F;
      extra = 1;
    } else if (c >= 0xE0 && c <= 0xEF) {
      cp = c & 0x0F;
      extra = 2;
    } else if (c >= 0xF0 && c <= 0xF4) {
      cp = c & 0x07;
      extra = 3;
    } else {
      return false;
    }
    if (i + static_cast<size_t>(extra) >= s.size() && extra > 0) return false;
    for (int k = 1; k <= extra; ++k) {
      const unsigned char cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    if ((extra == 2 && cp < 0x800) || (extra == 3 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    out->push_back(cp);
    i += 1 + extra;
  }
  return true;
}

std::vector<char16_t> Utf16Units(const std::string& s, const std::string& where) {
  std::vector<char32_t> cps;
  if (!DecodeUtf8(s, &cps)) throw InputError("member name is not valid UTF-8", where);
  std::vector<char16_t> units;
  units.reserve(cps.size());
  for (char32_t cp : cps) {
    if (cp >= 0x10000) {
      cp -= 0x10000;
      units.push_back(static_cast<char16_t>(0xD800 + (cp >> 10)));
      units.push_back(static_cast<char16_t>(0xDC00 + (cp & 0x3FF)));
    } else {
      units.push_back(static_cast<char16_t>(cp));
    }
  }
  return units;
}

void AppendString(const std::string& s, const std::string& where, std::string* out) {
  std::vector<char32_t> cps;
  if (!DecodeUtf8(s, &cps)) throw InputError("string is not valid UTF-8", where);
  static const char kHex[] = "0123456789abcdef";
  out->push_back('"');
  for (const char c : s) {
    const unsigned char u = static_cast<unsigned char>(c);
    switch (c) {
      case '"':
        *out += "\\\"";
        break;
      case '\\':
        *out += "\\\\";
        break;
      case '\b':
        *out += "\\b";
        break;
      case '\f':
        *out += "\\f";
        break;
      case '\n':
        *out += "\\n";
        break;
      case '\r':
        *out += "\\r";
        break;
      case '\t':
        *out += "\\t";
        break;
      default:
        if (u < 0x20) {
          *out += "\\u00";
          out->push_back(kHex[u >> 4]);
          out->push_back(kHex[u & 0xF]);
        } else {
          out->push_back(c);
        }
    }
  }
  out->push_back('"');
}

void AppendValue(const json& value, const std::string& where, int depth, std::string* out) {
  if (depth > kMaxJsonDepth) throw InputError("JSON nested too deeply", where);
  switch (value.type()) {
    case json::value_t::null:
      *out += "null";
      return;
    case json::value_t::boolean:
      *out += value.get<bool>() ? "true" : "false";
      return;
    case json::value_t::number_integer: {
      const std::int64_t n = value.get<std::int64_t>();
      const double d = static_cast<double>(n);
      // Exactly representable? (|n| <= 2^53 always is; larger only when the cast is exact.)
      if (d >= 9223372036854775808.0 || static_cast<std::int64_t>(d) != n) {
        throw InputError("integer " + std::to_string(n) + " is not exactly a double (I-JSON)",
                         where);
      }
      *out += FormatEs6Number(d, where);
      return;
    }
    case json::value_t::number_unsigned: {
      const std::uint64_t n = value.get<std::uint64_t>();
      const double d = static_cast<double>(n);
      if (d >= 18446744073709551616.0 || static_cast<std::uint64_t>(d) != n) {
        throw InputError("integer " + std::to_string(n) + " is not exactly a double (I-JSON)",
                         where);
      }
      *out += FormatEs6Number(d, where);
      return;
    }
    case json::value_t::number_float:
      *out += FormatEs6Number(value.get<double>(), where);
      return;
    case json::value_t::string:
      AppendString(value.get_ref<const std::string&>(), where, out);
      return;
    case json::value_t::array: {
      out->push_back('[');
      bool first = true;
      for (const auto& element : value) {
        if (!first) out->push_back(',');
        first = false;
        AppendValue(element, where, depth + 1, out);
      }
      out->push_back(']');
      return;
    }
    case json::value_t::object: {
      std::vector<std::pair<std::vector<char16_t>, const std::string*>> keys;
      keys.reserve(value.size());
      for (auto it = value.begin(); it != value.end(); ++it) {
        keys.emplace_back(Utf16Units(it.key(), where), &it.key());
      }
      std::sort(keys.begin(), keys.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
      out->push_back('{');
      bool first = true;
      for (const auto& [units, key] : keys) {
        if (!first) out->push_back(',');
        first = false;
        AppendString(*key, where, out);
        out->push_back(':');
        AppendValue(value.at(*key), where + "/" + *key, depth + 1, out);
      }
      out->push_back('}');
      return;
    }
    case json::value_t::binary:
    case json::value_t::discarded:
      break;
  }
  throw InputError("value outside the JSON data model (binary or discarded)", where);
}

}  // namespace

std::string FormatEs6Number(double value, const std::string& where) {
  if (!std::isfinite(value)) {
    throw InputError("number " + std::string(std::isnan(value) ? "NaN" : "infinity") +
                         " has no JSON form (RFC 8785 section 3.2.2.3)",
                     where);
  }
  if (value == 0) return "0";  // also -0
  std::string out;
  if (value < 0) {
    out.push_back('-');
    value = -value;
  }
  // Shortest round-trip digits in scientific form: d[.ddd]e(+|-)XX.
  std::array<char, 64> buf;
  const auto res =
      std::to_chars(buf.data(), buf.data() + buf.size(), value, std::chars_format::scientific);
  SAFED_CHECK(res.ec == std::errc(), "to_chars failed");
  const std::string_view sci(buf.data(), static_cast<size_t>(res.ptr - buf.data()));
  const size_t e_pos = sci.find('e');
  SAFED_CHECK(e_pos != std::string_view::npos, "to_chars scientific without exponent");
  std::string digits;
  for (size_t i = 0; i < e_pos; ++i) {
    if (sci[i] != '.') digits.push_back(sci[i]);
  }
  int exponent = 0;
  const std::string_view exp_text = sci.substr(e_pos + 1);
  const char* exp_begin = exp_text.data() + (exp_text[0] == '+' ? 1 : 0);
  const auto exp_res = std::from_chars(exp_begin, exp_text.data() + exp_text.size(), exponent);
  SAFED_CHECK(exp_res.ec == std::errc(), "bad exponent from to_chars");
  // ECMA-262 7.1.12.1: value = s * 10^(n-k), k digits.
  const int k = static_cast<int>(digits.size());
  const int n = exponent + 1;
  if (k <= n && n <= 21) {
    out += digits;
    out.append(static_cast<size_t>(n - k), '0');
  } else if (0 < n && n <= 21) {
    out += digits.substr(0, static_cast<size_t>(n));
    out.push_back('.');
    out += digits.substr(static_cast<size_t>(n));
  } else if (-6 < n && n <= 0) {
    out += "0.";
    out.append(static_cast<size_t>(-n), '0');
    out += digits;
  } else {
    out.push_back(digits[0]);
    if (k > 1) {
      out.push_back('.');
      out += digits.substr(1);
    }
    out.push_back('e');
    out.push_back(n - 1 >= 0 ? '+' : '-');
    out += std::to_string(std::abs(n - 1));
  }
  return out;
}

std::string Canonicalize(const nlohmann::json& value, const std::string& where) {
  std::string out;
  AppendValue(value, where, 0, &out);
  return out;
}

}  // namespace safed::certificates

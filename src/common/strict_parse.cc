#include "common/strict_parse.h"

#include <algorithm>
#include <cctype>
#include <set>
#include <vector>

#include "common/error.h"

namespace safed {
namespace {

using nlohmann::json;

// Watches the parser's events for duplicate member names and excessive nesting.
class StrictnessWatch {
 public:
  bool OnEvent(json::parse_event_t event, const json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        is_object_.push_back(event == json::parse_event_t::object_start);
        names_.emplace_back();
        if (static_cast<int>(is_object_.size()) > kMaxJsonDepth) too_deep_ = true;
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!is_object_.empty()) {
          is_object_.pop_back();
          names_.pop_back();
        }
        break;
      case json::parse_event_t::key:
        if (!names_.empty() && parsed.is_string() &&
            !names_.back().insert(parsed.get<std::string>()).second && duplicate_.empty()) {
          duplicate_ = parsed.get<std::string>();
        }
        break;
      case json::parse_event_t::value:
        break;
    }
    return true;
  }
  bool too_deep() const { return too_deep_; }
  const std::string& duplicate() const { return duplicate_; }

 private:
  // One entry per open container: the member names seen so far (objects), or nothing (arrays).
  std::vector<std::set<std::string>> names_;
  std::vector<bool> is_object_;
  std::string duplicate_;
  bool too_deep_ = false;
};

StrictJsonResult Refusal(StrictJsonError error, std::string message) {
  StrictJsonResult result;
  result.error = error;
  result.message = std::move(message);
  result.value = nullptr;
  return result;
}

// Whether the token around byte `byte` (1-based, as nlohmann reports it) spells NaN or
// Infinity in one of the ways issuers write them.
bool IsNonFiniteToken(std::string_view bytes, size_t byte) {
  if (byte == 0) return false;
  size_t pos = std::min(byte - 1, bytes.size());
  auto token_char = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '+' || c == '.';
  };
  size_t start = pos;
  while (start > 0 && token_char(bytes[start - 1])) --start;
  size_t end = pos;
  while (end < bytes.size() && token_char(bytes[end])) ++end;
  const std::string token(bytes.substr(start, end - start));
  for (const char* bad : {"NaN", "-NaN", "+NaN", "Infinity", "-Infinity", "+Infinity", "nan",
                          "-nan", "inf", "-inf", "+inf"}) {
    if (token == bad) return true;
  }
  return false;
}

// A syntax error, told apart from a NaN/Infinity token or a number overflow: issuers that
// write NaN (Python's json.dumps does) are the common way a non-finite value reaches a file.
StrictJsonResult SyntaxRefusal(std::string_view bytes, const json::parse_error& e) {
  const std::string what = e.what();
  const bool non_finite =
      what.find("number overflow") != std::string::npos || IsNonFiniteToken(bytes, e.byte);
  if (non_finite) {
    return Refusal(StrictJsonError::kNonFinite,
                   "non-finite number (NaN, Infinity or overflow) "
                   "at byte " +
                       std::to_string(e.byte) + " (" + what + ")");
  }
  return Refusal(StrictJsonError::kSyntax, std::string("not JSON (") + what + ")");
}

}  // namespace

StrictJsonResult ParseStrictJson(std::string_view bytes) {
  if (bytes.find('\0') != std::string_view::npos) {
    return Refusal(StrictJsonError::kSyntax,
                   "not JSON (NUL byte at offset " + std::to_string(bytes.find('\0')) + ")");
  }
  StrictnessWatch watch;
  auto callback = [&watch](int /*depth*/, json::parse_event_t event, json& parsed) {
    return watch.OnEvent(event, parsed);
  };
  StrictJsonResult result;
  try {
    result.value = json::parse(bytes.begin(), bytes.end(), callback, /*allow_exceptions=*/true,
                               /*ignore_comments=*/false);
  } catch (const json::parse_error& e) {
    return SyntaxRefusal(bytes, e);
  } catch (const json::out_of_range& e) {
    // id 406: "number overflow parsing '1e999'".
    if (e.id == 406) {
      return Refusal(StrictJsonError::kNonFinite,
                     std::string("non-finite number (") + e.what() + ")");
    }
    return Refusal(StrictJsonError::kSyntax, std::string("not JSON (") + e.what() + ")");
  } catch (const json::exception& e) {
    return Refusal(StrictJsonError::kSyntax, std::string("not JSON (") + e.what() + ")");
  }
  if (watch.too_deep()) {
    return Refusal(StrictJsonError::kTooDeep,
                   "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  }
  if (!watch.duplicate().empty()) {
    return Refusal(StrictJsonError::kDuplicateKey,
                   "duplicate member name '" + watch.duplicate() + "'");
  }
  return result;
}

nlohmann::json ParseStrictJsonOrThrow(std::string_view bytes, const std::string& where) {
  StrictJsonResult r = ParseStrictJson(bytes);
  if (!r.ok()) throw InputError(r.message, where);
  return std::move(r.value);
}

}  // namespace safed

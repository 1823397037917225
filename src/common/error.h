// Two tiers of failure (Drake common/drake_throw.h):
//  - bad user input throws InputError, whose message names the offending value and where it
//    came from (file:line:column, option name, field);
//  - a check that refuses (certificate invalid, bound unsupported) throws CheckRefused;
//  - a broken internal invariant aborts via SAFED_CHECK.
// The CLI maps InputError to exit 2 and CheckRefused to exit 3, printing one line
// "safed: error: <what>: <where>".
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace safed {

// Bad user input. `what` says what is wrong (with the offending value), `where` says where it
// came from ("data.csv:12:3", "--samples", "model.json: field 'sha256'").
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& what, const std::string& where)
      : std::runtime_error(what + ": " + where), what_(what), where_(where) {}
  const std::string& problem() const { return what_; }
  const std::string& location() const { return where_; }

 private:
  std::string what_;
  std::string where_;
};

// A check refused (exit code 3): the input was well formed but does not pass.
class CheckRefused : public std::runtime_error {
 public:
  CheckRefused(const std::string& what, const std::string& where)
      : std::runtime_error(what + ": " + where) {}
};

// `text` safe to print on a terminal: every byte of a control character (C0, DEL, and the C1
// controls U+0080..U+009F, so ESC sequences and CSI cannot act) and every byte that is not part
// of well-formed UTF-8 becomes "\xNN"; a backslash becomes "\\" so that the escapes are
// unambiguous; everything else (printable ASCII, well-formed UTF-8) is kept. A message quotes
// caller data (file names, JSON members): the CLI prints every error message through this.
std::string EscapeForTerminal(std::string_view text);

[[noreturn]] void AbortInvariant(const char* condition, const char* file, int line,
                                 const std::string& message);

}  // namespace safed

// Aborts with a message for a broken internal invariant (never for user input).
#define SAFED_CHECK(cond, msg)                                            \
  do {                                                                    \
    if (!(cond)) ::safed::AbortInvariant(#cond, __FILE__, __LINE__, msg); \
  } while (0)

#include "common/error.h"

#include <cstdio>
#include <cstdlib>

namespace safed {

void AbortInvariant(const char* condition, const char* file, int line,
                    const std::string& message) {
  std::fprintf(stderr, "safed: internal error: invariant '%s' failed at %s:%d: %s\n", condition,
               file, line, message.c_str());
  std::abort();
}

}  // namespace safed

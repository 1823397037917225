// Whole-file I/O with located errors, and atomic replacement so that a failed write never
// leaves a partial file behind.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace safed {

// Reads a whole file. Throws InputError("cannot read file (<reason>)", path).
std::string ReadFileBytes(const std::string& path);

// Writes `bytes` to `path` atomically: a temporary file in the same directory, flushed, then
// renamed over `path`. Throws InputError("cannot write file (<reason>)", path); on failure the
// temporary is removed and any existing `path` is untouched.
void WriteFileAtomic(const std::string& path, std::string_view bytes);

// Throws InputError naming `path` unless a file could be created or replaced there (its
// directory exists and is writable, and `path` is not a directory). Creates nothing.
void CheckWritablePath(const std::string& path);

// Shortest decimal that round-trips to the same double (std::to_chars), e.g. "0.1", "-3e-07".
// Requires a finite value.
std::string FormatDouble(double value);

// The names separated by ", " ("" for none).
std::string JoinNames(const std::vector<std::string>& names);

}  // namespace safed

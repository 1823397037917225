#include "common/file_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "common/error.h"

namespace safed {

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(std::string("cannot read file (") + std::strerror(errno) + ")", path);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw InputError("cannot read file (I/O error)", path);
  return std::move(buffer).str();
}

void WriteFileAtomic(const std::string& path, std::string_view bytes) {
  if (path.empty()) throw InputError("empty output path", "<output>");
  std::string tmp = path + ".tmp.XXXXXX";
  int fd = ::mkstemp(tmp.data());
  if (fd < 0) {
    throw InputError(std::string("cannot write file (") + std::strerror(errno) + ")", path);
  }
  const char* data = bytes.data();
  size_t left = bytes.size();
  while (left > 0) {
    ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string reason = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw InputError("cannot write file (" + reason + ")", path);
    }
    data += n;
    left -= static_cast<size_t>(n);
  }
  // mkstemp creates 0600; data files are ordinary 0644 (less the umask).
  mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string reason = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw InputError("cannot write file (" + reason + ")", path);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw InputError("cannot write file (" + reason + ")", path);
  }
}

void CheckWritablePath(const std::string& path) {
  if (path.empty()) throw InputError("empty output path", "<output>");
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    throw InputError("output path is a directory", path);
  }
  const auto slash = path.find_last_of('/');
  const std::string dir =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw InputError(std::string("cannot write file (") + std::strerror(errno) + ")", path);
  }
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

std::string FormatDouble(double value) {
  SAFED_CHECK(std::isfinite(value), "FormatDouble needs a finite value");
  std::array<char, 32> buf;
  auto result = std::to_chars(buf.data(), buf.data() + buf.size(), value);
  SAFED_CHECK(result.ec == std::errc(), "to_chars failed");
  return std::string(buf.data(), result.ptr);
}

}  // namespace safed

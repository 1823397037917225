// Progress reporting for long work, on stderr: a redrawn bar on a terminal, plain lines at
// every 10 % otherwise (logs, CI), nothing when disabled. Not thread safe.
#pragma once

#include <cstdint>
#include <string>

namespace safed {

class Progress {
 public:
  // `total` > 0 units of work, described by `label`.
  Progress(std::string label, std::int64_t total, bool enabled = true);
  ~Progress();
  void Update(std::int64_t done);
  void Finish();

 private:
  std::string label_;
  std::int64_t total_;
  bool enabled_;
  bool tty_;
  int last_shown_ = -1;  // percent (tty) or decile (plain) last printed
  bool finished_ = false;
};

}  // namespace safed

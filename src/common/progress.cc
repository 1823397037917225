#include "common/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace safed {

Progress::Progress(std::string label, std::int64_t total, bool enabled)
    : label_(std::move(label)),
      total_(std::max<std::int64_t>(total, 1)),
      enabled_(enabled),
      tty_(::isatty(STDERR_FILENO) == 1) {}

// Without Finish() (an exception unwinding), only end the bar's line: never claim 100 %.
Progress::~Progress() {
  if (enabled_ && !finished_ && tty_ && last_shown_ >= 0) std::fputc('\n', stderr);
}

void Progress::Update(std::int64_t done) {
  if (!enabled_ || finished_) return;
  done = std::clamp<std::int64_t>(done, 0, total_);
  const int percent = static_cast<int>(100 * done / total_);
  if (tty_) {
    if (percent == last_shown_) return;
    last_shown_ = percent;
    constexpr int kWidth = 30;
    const int filled = percent * kWidth / 100;
    std::fprintf(stderr, "\r%s [%.*s%.*s] %3d%% %lld/%lld", label_.c_str(), filled,
                 "##############################", kWidth - filled,
                 "                              ", percent, static_cast<long long>(done),
                 static_cast<long long>(total_));
    std::fflush(stderr);
  } else {
    const int decile = percent / 10;
    if (decile == last_shown_) return;
    last_shown_ = decile;
    std::fprintf(stderr, "%s: %d%% (%lld/%lld)\n", label_.c_str(), decile * 10,
                 static_cast<long long>(done), static_cast<long long>(total_));
  }
}

void Progress::Finish() {
  if (!enabled_ || finished_) return;
  Update(total_);
  finished_ = true;
  if (tty_) std::fputc('\n', stderr);
}

}  // namespace safed

#include "app/progress.h"

#include <unistd.h>

#include <cmath>

namespace app {

ProgressLine::ProgressLine(bool quiet)
    : interactive_(!quiet && isatty(STDERR_FILENO) == 1),
      quiet_(quiet),
      start_(std::chrono::steady_clock::now()) {}

ProgressLine::~ProgressLine() {
  if (dirty_) std::fputc('\n', stderr);
}

std::string format_duration(double seconds) {
  char buf[64];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 60) {
    std::snprintf(buf, sizeof buf, "%.1fs", seconds);
  } else if (seconds < 3600) {
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(seconds / 60),
                  static_cast<int>(seconds) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(seconds / 3600),
                  (static_cast<int>(seconds) / 60) % 60);
  }
  return buf;
}

void ProgressLine::update(double fraction, const std::string& text) {
  if (!interactive_) return;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::string eta = "?";
  if (fraction > 0.0 && fraction <= 1.0)
    eta = format_duration(elapsed * (1.0 - fraction) / fraction);
  std::fprintf(stderr, "\r\033[K%5.1f%% %s  elapsed %s  ETA %s", 100.0 * fraction, text.c_str(),
               format_duration(elapsed).c_str(), eta.c_str());
  std::fflush(stderr);
  dirty_ = true;
}

void ProgressLine::finish(const std::string& text) {
  if (quiet_) return;
  if (dirty_) std::fprintf(stderr, "\r\033[K");
  dirty_ = false;
  std::fprintf(stderr, "%s\n", text.c_str());
}

}  // namespace app

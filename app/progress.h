// Progress reporting for long commands: a live line with rate and ETA on a terminal, one
// summary line otherwise (DESIGN.md 2). Writes to stderr only.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace app {

class ProgressLine {
 public:
  explicit ProgressLine(bool quiet = false);
  ~ProgressLine();

  bool interactive() const { return interactive_; }

  // Replaces the live line (terminal only). `fraction` in [0, 1] drives the ETA.
  void update(double fraction, const std::string& text);
  // Ends the live line and prints `text` as a permanent line (always, unless quiet).
  void finish(const std::string& text);

 private:
  bool interactive_;
  bool quiet_;
  bool dirty_ = false;
  std::chrono::steady_clock::time_point start_;
};

// "1h02m", "3m05s", "12.3s"
std::string format_duration(double seconds);

}  // namespace app

// Subcommands of the yieldscale executable. Each takes the arguments after its name and
// returns the process exit code: 0 ok, 1 runtime failure, 2 bad input (DESIGN.md 2).
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace app {

// Bad command-line input: printed as "error: ..." with exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

int simulate_command(const std::vector<std::string>& args);
int inspect_command(const std::vector<std::string>& args);
int export_command(const std::vector<std::string>& args);
int study_command(const std::vector<std::string>& args);
int report_command(const std::vector<std::string>& args);

}  // namespace app

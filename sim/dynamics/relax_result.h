// RelaxResult: what a relaxation did and why it stopped (in the manner of a solver summary:
// the default says it never ran).
#pragma once

#include <string>

namespace sim {

struct RelaxResult {
  bool converged = false;
  long long iterations = 0;
  long long force_evaluations = 0;
  double max_force = 0.0;  // largest net force on a particle at the end, units K D_s
  std::string reason = "not run";
};

}  // namespace sim

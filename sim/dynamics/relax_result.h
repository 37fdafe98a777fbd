// RelaxResult: what a relaxation did and why it stopped (in the manner of a solver summary:
// the default says it never ran).
#pragma once

#include <string>
#include <utility>

namespace sim {

struct RelaxResult {
  bool converged = false;
  long long iterations = 0;
  long long force_evaluations = 0;
  double max_force = 0.0;  // largest net force on a particle at the end, units K D_s
  std::string reason = "not run";
};

// What every relaxer returns at its end: whether it converged, its iterations, the largest force
// at the final positions, the force evaluations it made (a difference of the system's counter)
// and why it stopped.
inline RelaxResult relax_result(bool converged, long long iterations, double max_force,
                                long long force_evaluations, std::string reason) {
  RelaxResult r;
  r.converged = converged;
  r.iterations = iterations;
  r.force_evaluations = force_evaluations;
  r.max_force = max_force;
  r.reason = std::move(reason);
  return r;
}

}  // namespace sim

// Parameters of a collapse fit: the six physical ones reported (DESIGN.md section 6), their
// bounds, and the internal, O(1)-scaled state the Ceres problem works on.
//
//   mu_c                 critical stress ratio, shared by every observable
//   nu                   nu_slip: F and <gamma_slip>
//   beta_over_nu         beta_slip / nu_slip (exponent of L in <gamma_slip> at fixed x)
//   nu_ms                <gamma_ms>
//   beta_ms_over_nu_ms   beta_ms / nu_ms
//   omega                correction-to-scaling exponent, shared
//
// Not here: which parameters a fit frees (collapse_fit.h).
#pragma once

#include <array>
#include <optional>
#include <string_view>

#include "fits/scaling_model.h"
#include "fits/table.h"

namespace fits {

enum class Parameter { kMuC = 0, kNu, kBetaOverNu, kNuMs, kBetaMsOverNuMs, kOmega };
inline constexpr int kNumParameters = 6;
inline constexpr std::array<Parameter, kNumParameters> kAllParameters = {Parameter::kMuC,
                                                                         Parameter::kNu,
                                                                         Parameter::kBetaOverNu,
                                                                         Parameter::kNuMs,
                                                                         Parameter::kBetaMsOverNuMs,
                                                                         Parameter::kOmega};

const char* parameter_name(Parameter p);
std::optional<Parameter> parse_parameter(std::string_view name);
inline int index_of(Parameter p) { return static_cast<int>(p); }

// Bounds of the physical parameters; mu_c is bounded by the mu range of the fitted data.
struct Bounds {
  double nu_min = 0.2;
  double nu_max = 10.0;
  double beta_over_nu_min = -10.0;
  double beta_over_nu_max = 10.0;
  double omega_min = 0.1;
  double omega_max = 5.0;
};

// The internal state: one array per Ceres parameter block (stable addresses while a problem
// lives). Shapes and corrections are per observable (index_of(Observable)); F uses the first
// kFractionCorrections corrections.
struct ParameterState {
  double m[1] = {0.0};  // (mu_c - mu_c0) / w
  double nu[1] = {1.0};
  double nu_ms[1] = {1.0};
  double beta_over_nu[1] = {0.0};
  double beta_ms_over_nu_ms[1] = {0.0};
  double omega[1] = {1.0};
  std::array<std::array<double, kMaxShapeTerms>, kNumObservables> shape{};
  std::array<std::array<double, kStrainCorrections>, kNumObservables> corrections{};

  double physical(Parameter p, const ScaledAxes& axes) const;
  // nu of the scaled variable of `observable` (nu_ms for gamma_ms, nu otherwise).
  double nu_of(int observable) const { return observable == 2 ? nu_ms[0] : nu[0]; }
  double beta_of(int observable) const {
    return observable == 2 ? beta_ms_over_nu_ms[0] : beta_over_nu[0];
  }
  ModelCoefficients coefficients(int observable, int terms) const;
};

}  // namespace fits

#include "fits/parameters.h"

namespace fits {

const char* parameter_name(Parameter p) {
  switch (p) {
    case Parameter::kMuC:
      return "mu_c";
    case Parameter::kNu:
      return "nu";
    case Parameter::kBetaOverNu:
      return "beta_over_nu";
    case Parameter::kNuMs:
      return "nu_ms";
    case Parameter::kBetaMsOverNuMs:
      return "beta_ms_over_nu_ms";
    case Parameter::kOmega:
      return "omega";
  }
  return "?";
}

std::optional<Parameter> parse_parameter(std::string_view name) {
  for (const Parameter p : kAllParameters) {
    if (name == parameter_name(p)) return p;
  }
  return std::nullopt;
}

double ParameterState::physical(Parameter p, const ScaledAxes& axes) const {
  switch (p) {
    case Parameter::kMuC:
      return axes.mu_c_of(m[0]);
    case Parameter::kNu:
      return nu[0];
    case Parameter::kBetaOverNu:
      return beta_over_nu[0];
    case Parameter::kNuMs:
      return nu_ms[0];
    case Parameter::kBetaMsOverNuMs:
      return beta_ms_over_nu_ms[0];
    case Parameter::kOmega:
      return omega[0];
  }
  return 0.0;
}

ModelCoefficients ParameterState::coefficients(int observable, int terms) const {
  ModelCoefficients c;
  c.m = m[0];
  c.nu = nu_of(observable);
  c.beta_over_nu = beta_of(observable);
  c.shape = shape[static_cast<std::size_t>(observable)];
  c.terms = terms;
  c.corrections = corrections[static_cast<std::size_t>(observable)];
  if (observable == 0) c.corrections[2] = 0.0;
  c.omega = omega[0];
  return c;
}

}  // namespace fits

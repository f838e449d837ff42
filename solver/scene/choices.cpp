#include "scene/choices.hpp"

namespace drumcal {

// Each list is in the order the key table shows it.
const Registry<GranularTemperatureForm>& granular_temperature_forms() {
  static const Registry<GranularTemperatureForm> r(
      "granular temperature model", {{"algebraic", GranularTemperatureForm::kAlgebraic},
                                     {"transport", GranularTemperatureForm::kTransport}});
  return r;
}
const Registry<ConvectionScheme>& convection_schemes() {
  static const Registry<ConvectionScheme> r(
      "convection scheme", {{"upwind", ConvectionScheme::kUpwind},
                            {"linear_upwind", ConvectionScheme::kLinearUpwind}});
  return r;
}
const Registry<RunMode>& run_modes() {
  static const Registry<RunMode> r("mode", {{"steady", RunMode::kSteady}, {"transient", RunMode::kTransient}});
  return r;
}
const Registry<StepKind>& step_kinds() {
  static const Registry<StepKind> r("step", {{"segregated", StepKind::kSegregated}, {"coupled", StepKind::kCoupled}});
  return r;
}
const Registry<InitialBed>& initial_beds() {
  static const Registry<InitialBed> r(
      "initial bed", {{"uniform", InitialBed::kUniform}, {"lithostatic", InitialBed::kLithostatic}});
  return r;
}
const Registry<SteadyMethod>& steady_methods() {
  static const Registry<SteadyMethod> r(
      "steady method", {{"anderson", SteadyMethod::kAnderson}, {"newton_krylov", SteadyMethod::kNewtonKrylov}});
  return r;
}
const Registry<WallThetaFlux>& wall_theta_fluxes() {
  static const Registry<WallThetaFlux> r(
      "granular-energy wall flux",
      {{"johnson_jackson", WallThetaFlux::kJohnsonJackson}, {"zero", WallThetaFlux::kZero}});
  return r;
}
const Registry<RadialDistribution>& radial_distributions() {
  static const Registry<RadialDistribution> r("radial distribution",
                                              {{"ogawa", RadialDistribution::kOgawa}});
  return r;
}
const Registry<GasWall>& gas_walls() {
  static const Registry<GasWall> r("gas wall condition", {{"no_slip", GasWall::kNoSlip}});
  return r;
}

}  // namespace drumcal
